m2d_test(test_train SOURCES test_gemm.cpp test_layers.cpp test_predictor.cpp test_optimizer.cpp test_oracle.cpp)
