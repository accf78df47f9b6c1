# The Python module (python/) against the tools it mirrors; not run (77) where it isn't built.
add_test(NAME python_module
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_module.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR} "${M2D_CORPUS_DIR}")
set_tests_properties(python_module PROPERTIES LABELS fast TIMEOUT 300 SKIP_RETURN_CODE 77
                     ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python")
