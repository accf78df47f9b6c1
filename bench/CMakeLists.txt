# m2d-bench: every kernel variant and the graph on the paper shapes (bench/shapes/*.txt).
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(bench_srcs)
  add_executable(m2d-bench ${bench_srcs})
  target_link_libraries(m2d-bench PRIVATE m2d CLI11::CLI11)
endif()
