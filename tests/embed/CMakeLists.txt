# Embedding (issue 8): the C API, the install tree, the server, manifest shards.
m2d_test(test_capi SOURCES test_capi.cpp)
add_dependencies(test_capi m2d_shared)

add_test(NAME embed_install_example
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_example.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
list(JOIN M2D_SANITIZER_FLAGS " " m2d_example_flags)   # the sanitizer build's, see CMakeLists.txt
set_tests_properties(embed_install_example PROPERTIES LABELS fast TIMEOUT 300
                     ENVIRONMENT "CC=${CMAKE_C_COMPILER};M2D_EXAMPLE_FLAGS=${m2d_example_flags};M2D_EXAMPLE_LIBS=${M2D_SANITIZER_LIBS}")

add_test(NAME embed_shard_resume
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/shard_resume.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR})
set_tests_properties(embed_shard_resume PROPERTIES LABELS fast TIMEOUT 300)

if(TARGET m2d-server)
  add_test(NAME embed_server
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/server_load.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PROJECT_SOURCE_DIR} 8 2)
  set_tests_properties(embed_server PROPERTIES LABELS fast TIMEOUT 300)
endif()
