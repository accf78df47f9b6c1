m2d_test(test_weights SOURCES test_weights.cpp test_weights_corrupt.cpp test_weights_interop.cpp)
# The corruption and interop tests run m2d-convert and tools/*.py.
add_dependencies(test_weights m2d-convert)
