# One executable per tools/m2d_<name>.cpp, named m2d-<name>; the logic lives in the modules.
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/m2d_*.cpp)
foreach(src IN LISTS tool_srcs)
  get_filename_component(stem ${src} NAME_WE)
  string(REPLACE "_" "-" exe ${stem})
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE m2d CLI11::CLI11)
endforeach()
