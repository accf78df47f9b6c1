m2d_test(test_train SOURCES test_gemm.cpp test_layers.cpp test_predictor.cpp test_optimizer.cpp test_oracle.cpp
         test_predictor_io.cpp test_coascent.cpp test_embed.cpp)
# The co-ascent simulation on two seeds: tens of seconds on 2 cores.
m2d_test(test_train_simulate SOURCES test_simulate.cpp LABELS slow)
