m2d_test(test_gemm_bf16 SOURCES test_gemm_bf16.cpp test_bf16_graph.cpp)
m2d_test(test_kernels SOURCES test_conv2d.cpp test_conv_transpose.cpp test_linear.cpp test_fast_graph.cpp)
m2d_test(test_small_kernels SOURCES test_deconv_narrow.cpp test_small_kernels.cpp test_graph_invariance.cpp)
m2d_test(test_widen SOURCES test_widen.cpp)
