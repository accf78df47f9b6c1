# m2d_module(<name> [DEPS targets...]): an OBJECT library m2d_<name> from every .cpp under the
# folder of the calling CMakeLists.txt (recursively). The objects of every module are compiled
# once and go into both libm2d.a and libm2d.so (top-level CMakeLists.txt). Per-file ISA flags by file name:
#   *_avx2.cpp   -mavx2 -mfma -mf16c            (skipped when the compiler can't)
#   *_avx512.cpp -mavx512f/bw/dq/vl -mfma       (skipped when the compiler can't or M2D_ENABLE_AVX512=OFF)
#   *_ref.cpp    -ffp-contract=off              (reference kernels: no FMA contraction)
# A module compiled without a variant sees M2D_HAS_AVX2 / M2D_HAS_AVX512 as 0 and must not call it.
function(m2d_module name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  set(kept "")
  foreach(src IN LISTS srcs)
    if(src MATCHES "_avx512\\.cpp$")
      if(NOT M2D_HAS_AVX512)
        continue()
      endif()
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "-mavx512f;-mavx512bw;-mavx512dq;-mavx512vl;-mfma;-mf16c")
    elseif(src MATCHES "_avx2\\.cpp$")
      if(NOT M2D_HAS_AVX2)
        continue()
      endif()
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-mf16c")
    elseif(src MATCHES "_ref\\.cpp$")
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
    endif()
    list(APPEND kept ${src})
  endforeach()
  if(NOT kept)
    # A folder with no sources yet still provides its (empty) target.
    set(stub ${CMAKE_CURRENT_BINARY_DIR}/m2d_${name}_empty.cpp)
    file(WRITE ${stub} "// generated: module ${name} has no sources yet\n")
    set(kept ${stub})
  endif()
  add_library(m2d_${name} OBJECT ${kept})
  # Hidden visibility: libm2d.so exports only what is marked M2D_API (include/m2d.h).
  set_target_properties(m2d_${name} PROPERTIES C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden
                        VISIBILITY_INLINES_HIDDEN ON)
  set_property(GLOBAL APPEND PROPERTY M2D_MODULES m2d_${name})
  target_include_directories(m2d_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_definitions(m2d_${name} PUBLIC
    M2D_HAS_AVX2=$<BOOL:${M2D_HAS_AVX2}> M2D_HAS_AVX512=$<BOOL:${M2D_HAS_AVX512}>)
  if(ARG_DEPS)
    target_link_libraries(m2d_${name} PUBLIC ${ARG_DEPS})
  endif()
  if(M2D_WITH_OPENMP)
    target_link_libraries(m2d_${name} PUBLIC OpenMP::OpenMP_CXX)
  endif()
endfunction()

# m2d_test(<name> SOURCES files... [LABELS fast|slow...] [TIMEOUT s] [CORPUS]): one doctest
# executable, registered with ctest. Tests find the repo, their data (tests/data), the optional
# full corpus and the tools through macros. CORPUS: the executable's TEST_SUITE("corpus") cases
# need the whole corpus (-DM2D_CORPUS_DIR); they become their own entry, <name>_corpus (label
# slow), which ctest reports as skipped, with the reason in its output, when the corpus is not
# configured (tests/corpus.h: M2D_REQUIRE_CORPUS).
function(m2d_test name)
  cmake_parse_arguments(ARG "CORPUS" "TIMEOUT" "SOURCES;LABELS;DEPS" ${ARGN})
  # doctest's main() is compiled once for every suite (it is the slowest file to compile).
  if(NOT TARGET m2d_doctest_main)
    add_library(m2d_doctest_main OBJECT ${PROJECT_SOURCE_DIR}/tests/doctest_main.cpp)
    target_link_libraries(m2d_doctest_main PRIVATE doctest::doctest)
  endif()
  add_executable(${name} ${ARG_SOURCES} $<TARGET_OBJECTS:m2d_doctest_main>)
  target_link_libraries(${name} PRIVATE m2d doctest::doctest ${ARG_DEPS})
  target_compile_definitions(${name} PRIVATE
    M2D_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    M2D_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
    M2D_CORPUS_DIR="${M2D_CORPUS_DIR}"
    M2D_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    M2D_PYTHON="/usr/bin/python3")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(NOT ARG_LABELS)
    set(ARG_LABELS fast)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  if(ARG_CORPUS)
    add_test(NAME ${name} COMMAND ${name} --test-suite-exclude=corpus WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
    add_test(NAME ${name}_corpus COMMAND ${name} --test-suite=corpus WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
    set_tests_properties(${name}_corpus PROPERTIES LABELS slow TIMEOUT 1800
                         SKIP_REGULAR_EXPRESSION "not run: the full corpus")
  else()
    add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  endif()
  set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT})
endfunction()
