# m2d-server: the HTTP front (docs/server.md), linked against libm2d.so through the C API only.
find_package(Threads REQUIRED)
find_package(OpenSSL COMPONENTS Crypto)
pkg_check_modules(HTTPLIB IMPORTED_TARGET cpp-httplib)
if(HTTPLIB_FOUND AND OPENSSL_FOUND)
  add_executable(m2d-server m2d_server.cpp http_guard.cpp inference_pool.cpp metrics.cpp)
  target_include_directories(m2d-server PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR})
  target_link_libraries(m2d-server PRIVATE m2d_shared PkgConfig::HTTPLIB OpenSSL::Crypto
                        nlohmann_json::nlohmann_json CLI11::CLI11 Threads::Threads)
  set_target_properties(m2d-server PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
else()
  message(STATUS "cpp-httplib or OpenSSL not found (apt-get install libcpp-httplib-dev libssl-dev): m2d-server not built")
endif()
