# The release: --version on every tool.
add_test(NAME release_versions
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/versions.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_VERSION})
set_tests_properties(release_versions PROPERTIES LABELS fast TIMEOUT 60)

# Outputs that travel: nothing written carries a path of the machine that made it.
add_test(NAME release_portable_outputs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/portable_outputs.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR})
set_tests_properties(release_portable_outputs PROPERTIES LABELS fast TIMEOUT 300)

# The Debian package: built, unpacked with dpkg-deb -x, the main job run from there.
find_program(M2D_DPKG_DEB dpkg-deb)
if(M2D_DPKG_DEB)
  add_test(NAME release_package
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/package.py ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
  set_tests_properties(release_package PROPERTIES LABELS fast TIMEOUT 300)
endif()

# Audio that lies about itself: truncated files read as far as they go, with a warning.
add_test(NAME release_truncated_audio
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/truncated_audio.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR})
set_tests_properties(release_truncated_audio PROPERTIES LABELS fast TIMEOUT 120 ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python")
