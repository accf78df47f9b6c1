# Predictor backprop, optimisers, co-ascent semi-supervised learning.
m2d_module(train DEPS m2d_nets m2d_common)
