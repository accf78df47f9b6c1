# libFuzzer targets: one executable per fuzz_<target>.cpp, built only with clang and
# M2D_BUILD_FUZZERS=ON (the top level then instruments every module for coverage, ASan and UBSan).
# `cmake --build build-fuzz --target m2d_fuzzers` builds them all into build-fuzz/fuzz/;
# scripts/fuzz.sh runs them on fuzz/corpus/<target>/.
file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
add_custom_target(m2d_fuzzers)
foreach(src IN LISTS fuzz_srcs)
  get_filename_component(stem ${src} NAME_WE)
  add_executable(${stem} ${src})
  target_link_libraries(${stem} PRIVATE m2d)
  target_link_options(${stem} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${stem} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_dependencies(m2d_fuzzers ${stem})
endforeach()

# The generator of fuzz/corpus/weight_file/ (see its header).
add_executable(m2d-fuzz-seeds ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cpp)
target_link_libraries(m2d-fuzz-seeds PRIVATE m2d)
set_target_properties(m2d-fuzz-seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
