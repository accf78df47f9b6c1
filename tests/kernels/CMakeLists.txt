m2d_test(test_gemm_bf16 SOURCES test_gemm_bf16.cpp test_bf16_graph.cpp)
m2d_test(test_kernels SOURCES test_conv2d.cpp test_conv_transpose.cpp test_linear.cpp test_fast_graph.cpp)
m2d_test(test_small_kernels SOURCES test_deconv_narrow.cpp test_small_kernels.cpp test_graph_invariance.cpp)
m2d_test(test_gemm_int8 SOURCES test_gemm_int8.cpp test_int8_graph.cpp)
# The same tests on a CPU without AVX-512 VNNI as far as m2d knows: the kernels' scalar twins, and
# an int8 model that loads and runs fp32.
add_test(NAME test_gemm_int8_novnni COMMAND test_gemm_int8 WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
set_tests_properties(test_gemm_int8_novnni PROPERTIES LABELS fast TIMEOUT 600 ENVIRONMENT M2D_CPU_DISABLE=avx512_vnni)
m2d_test(test_widen SOURCES test_widen.cpp)
