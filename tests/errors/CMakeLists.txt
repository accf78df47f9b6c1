# Issue 10: the bad-input matrix (docs/errors.md) and the weight-file-changes test.
m2d_test(test_errors SOURCES test_weight_file_changes.cpp)

# The valid model and library the matrix derives its bad inputs from.
add_executable(m2d-errors-fixture make_fixture.cpp)
target_link_libraries(m2d-errors-fixture PRIVATE m2d)
set_target_properties(m2d-errors-fixture PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

# The matrix runs the real tools; a case whose tool isn't built yet makes it SKIP (exit 77),
# never pass. The 2-hour clip is its own test, labelled slow.
add_test(NAME bad_input_matrix
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_matrix.py
                 --bin ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --fixture $<TARGET_FILE:m2d-errors-fixture>
                 --src ${PROJECT_SOURCE_DIR} --skip-slow)
set_tests_properties(bad_input_matrix PROPERTIES LABELS fast TIMEOUT 900 SKIP_RETURN_CODE 77)
add_test(NAME bad_input_matrix_long_clip
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_matrix.py
                 --bin ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} --fixture $<TARGET_FILE:m2d-errors-fixture>
                 --src ${PROJECT_SOURCE_DIR} --only-slow)
set_tests_properties(bad_input_matrix_long_clip PROPERTIES LABELS slow TIMEOUT 1200 SKIP_RETURN_CODE 77)
