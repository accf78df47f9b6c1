m2d_test(test_train SOURCES test_gemm.cpp test_layers.cpp test_predictor.cpp test_optimizer.cpp test_oracle.cpp
         test_predictor_io.cpp test_coascent.cpp test_embed.cpp)
# The co-ascent simulation on two seeds: tens of seconds on 2 cores.
m2d_test(test_train_simulate SOURCES test_simulate.cpp LABELS slow)
# The longest test of the suite (~130 s release, ~310 s under ASan): start it first, so that ctest -j 2
# runs the others beside it (a clean CI runner has no cost data of earlier runs).
set_tests_properties(test_train_simulate PROPERTIES COST 1000)
