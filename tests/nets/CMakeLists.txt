m2d_test(test_nets SOURCES test_reference_kernels.cpp test_bn_fold.cpp test_model.cpp)
