# The release: --version on every tool.
add_test(NAME release_versions
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/versions.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_VERSION})
set_tests_properties(release_versions PROPERTIES LABELS fast TIMEOUT 60)

# Outputs that travel: nothing written carries a path of the machine that made it.
add_test(NAME release_portable_outputs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/portable_outputs.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR})
set_tests_properties(release_portable_outputs PROPERTIES LABELS fast TIMEOUT 120)
