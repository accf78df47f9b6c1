m2d_test(test_weights SOURCES test_weights.cpp test_weights_corrupt.cpp test_weights_interop.cpp)
# The corruption and interop tests run m2d-convert and tools/*.py.
add_dependencies(test_weights m2d-convert)

# tools/m2dw.py and tools/convert.py against libxxhash, tools/m2d_torch.py and themselves.
add_test(NAME test_weights_py COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/weights/test_m2dw.py)
set_tests_properties(test_weights_py PROPERTIES LABELS fast TIMEOUT 600)
# The paper-size random model through the oracle: activations stay O(1) over 16 bottlenecks.
add_test(NAME test_weights_py_paper
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/weights/test_m2dw.py Torch.test_random_paper_model_keeps_activations_order_one)
set_tests_properties(test_weights_py_paper PROPERTIES LABELS slow TIMEOUT 600 ENVIRONMENT M2D_SLOW=1)
