cmake_minimum_required(VERSION 3.22)
project(m2d VERSION 0.2.0 LANGUAGES C CXX)

# Music to dance: a hand-written SIMD + OpenMP inference engine, audio front end, phrase cutter,
# predictor training and choreography tools. See README.md and docs/design.md.

option(M2D_WITH_ONEDNN   "convolutions through oneDNN, selectable at run time" OFF)
option(M2D_WITH_OPENMP   "OpenMP threading" ON)
option(M2D_ENABLE_AVX512 "build AVX-512 variants (picked at run time)" ON)
option(M2D_NATIVE        "-march=native: fastest here, crashes elsewhere" OFF)
option(M2D_BUILD_TESTS   "doctest suite" ON)
option(M2D_SANITIZE      "AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(M2D_BUILD_FUZZERS "libFuzzer targets in fuzz/ (clang; instruments everything with ASan+UBSan)" OFF)

# ccache, when installed, caches compiles across build folders (release, sanitizer, worktrees):
# a rebuild after a small change, or CI's second build of the same sources, costs seconds.
find_program(M2D_CCACHE ccache)
if(M2D_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${M2D_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${M2D_CCACHE})
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)   # the static modules also go into libm2d.so
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(M2D_NATIVE)
  add_compile_options(-march=native)
endif()
# The sanitizer build (docs/decisions/010-sanitizer-build.md): ASan + UBSan on every module, tool and test; the
# first UBSan report aborts. M2D_BUILD_FUZZERS implies it and adds libFuzzer's coverage counters
# (fuzzer-no-link) everywhere, so one clang build serves both the sanitizer suite and fuzz/
# (`make check-asan`). M2D_SANITIZER_FLAGS (compile and link) and M2D_SANITIZER_LIBS (end of the
# link line) are what a program linking this build's libm2d needs (the installed-example test
# builds examples/c with them).
set(M2D_SANITIZER_FLAGS "")
set(M2D_SANITIZER_LIBS "")
if(M2D_SANITIZE OR M2D_BUILD_FUZZERS)
  set(M2D_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_options(${M2D_SANITIZER_FLAGS})
  add_link_options(-fsanitize=address,undefined)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    # UBSan's C++ handlers (vptr) live in the C++ part of clang's runtime, which needs libstdc++;
    # a C program (or a program linked by the C driver) that links libm2d needs both.
    list(APPEND M2D_SANITIZER_FLAGS -fsanitize-link-c++-runtime)
    set(M2D_SANITIZER_LIBS -lstdc++)
  endif()
endif()
if(M2D_BUILD_FUZZERS)
  # Every module gets coverage counters, so the fuzzers see inside the parsers they call; only
  # the fuzz executables link libFuzzer's main (fuzz/CMakeLists.txt).
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "M2D_BUILD_FUZZERS needs clang: CC=clang CXX=clang++ cmake ... (fuzz/README.md)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# The suite's data lives in tests/data/. The whole audio corpus (every clip with its librosa
# fixtures, tests/data/README.md) adds the long cases; without it they are reported as skipped.
set(M2D_CORPUS_DIR "" CACHE PATH "the full audio corpus folder, for the long test cases (empty: they are skipped)")
if(M2D_CORPUS_DIR AND NOT EXISTS "${M2D_CORPUS_DIR}/corpus_manifest.json")
  message(FATAL_ERROR "M2D_CORPUS_DIR=${M2D_CORPUS_DIR}: no corpus_manifest.json there; pass the corpus folder itself")
endif()
if(NOT M2D_CORPUS_DIR)
  message(STATUS "M2D_CORPUS_DIR not set: the full-corpus test cases (*_corpus) will be reported as skipped")
endif()
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(M2dModule)

# ---- dependencies: all Debian packages, nothing downloaded (scripts/install-deps.sh) ----
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SOXR REQUIRED IMPORTED_TARGET soxr)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
if(M2D_WITH_OPENMP)
  find_package(OpenMP REQUIRED)
endif()
if(M2D_WITH_ONEDNN)
  # Debian's libdnnl-dev (2.x, OpenMP runtime). Its CMake package (dnnl-config.cmake) insists
  # on the OpenCL development files for its GPU runtime, which the CPU backend never uses, so the
  # header and library are looked up directly and wrapped as DNNL::dnnl.
  find_path(M2D_DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp)
  find_library(M2D_DNNL_LIBRARY NAMES dnnl)
  if(NOT M2D_DNNL_INCLUDE_DIR OR NOT M2D_DNNL_LIBRARY)
    message(FATAL_ERROR "M2D_WITH_ONEDNN=ON: oneDNN not found (header oneapi/dnnl/dnnl.hpp, library libdnnl); "
                        "install libdnnl-dev (scripts/install-deps.sh) or set CMAKE_PREFIX_PATH")
  endif()
  file(STRINGS ${M2D_DNNL_INCLUDE_DIR}/oneapi/dnnl/dnnl_version.h M2D_DNNL_VERSION_LINES REGEX "#define DNNL_VERSION_(MAJOR|MINOR|PATCH) ")
  string(REGEX REPLACE ".*MAJOR ([0-9]+).*MINOR ([0-9]+).*PATCH ([0-9]+).*" "\\1.\\2.\\3" M2D_DNNL_VERSION "${M2D_DNNL_VERSION_LINES}")
  if(M2D_DNNL_VERSION VERSION_LESS 2.6 OR NOT M2D_DNNL_VERSION VERSION_LESS 3.0)
    message(FATAL_ERROR "M2D_WITH_ONEDNN=ON: oneDNN ${M2D_DNNL_VERSION} found; backends/onednn uses the 2.x API (2.6 or later)")
  endif()
  if(NOT TARGET DNNL::dnnl)
    add_library(DNNL::dnnl SHARED IMPORTED)
    set_target_properties(DNNL::dnnl PROPERTIES IMPORTED_LOCATION ${M2D_DNNL_LIBRARY}
                          INTERFACE_INCLUDE_DIRECTORIES ${M2D_DNNL_INCLUDE_DIR})
  endif()
  message(STATUS "oneDNN ${M2D_DNNL_VERSION} (${M2D_DNNL_LIBRARY}): the onednn backend is on (backends/onednn)")
  add_compile_definitions(M2D_WITH_ONEDNN=1)   # only when on: a default build's command lines stay as they were
endif()

# ---- ISA probes: an old compiler drops the variant, not the build ----
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma -mf16c")
check_cxx_source_compiles("#include <immintrin.h>
  int main() { __m256 a = _mm256_set1_ps(1.f); a = _mm256_fmadd_ps(a, a, a); return (int)_mm256_cvtss_f32(a); }" M2D_HAS_AVX2)
set(CMAKE_REQUIRED_FLAGS "-mavx512f -mavx512bw -mavx512dq -mavx512vl -mfma")
check_cxx_source_compiles("#include <immintrin.h>
  int main() { __m512 a = _mm512_set1_ps(1.f); return (int)_mm512_cvtss_f32(a); }" M2D_HAS_AVX512_COMPILER)
unset(CMAKE_REQUIRED_FLAGS)
if(M2D_ENABLE_AVX512 AND M2D_HAS_AVX512_COMPILER)
  set(M2D_HAS_AVX512 ON)
else()
  set(M2D_HAS_AVX512 OFF)
endif()

# ---- modules: one static library per folder, dependencies pointing one way ----
# common <- kernels <- nets <- train ; audio, phrase never see nets; dance sees nets (K, M).
add_subdirectory(common)
add_subdirectory(kernels)
if(M2D_WITH_ONEDNN)
  add_subdirectory(backends/onednn)   # m2d_onednn: convolutions through oneDNN; nets calls it
endif()
add_subdirectory(nets)
if(M2D_WITH_ONEDNN)
  target_link_libraries(m2d_nets PUBLIC m2d_onednn)
endif()
add_subdirectory(audio)
add_subdirectory(phrase)
add_subdirectory(dance)
add_subdirectory(train)
add_subdirectory(capi)

# The whole engine: every module's objects in one static library (tools and tests link it) and
# one shared library (embedders). Object libraries linked directly contribute their objects;
# consumers of m2d_static only inherit their usage requirements.
get_property(M2D_MODULE_TARGETS GLOBAL PROPERTY M2D_MODULES)
# The version reaches the code through this one file (common/version.h: m2d::version_string()).
set_source_files_properties(${PROJECT_SOURCE_DIR}/cmake/m2d_version.cpp PROPERTIES
                            COMPILE_DEFINITIONS "M2D_VERSION_STRING=\"${PROJECT_VERSION}\"")
add_library(m2d_static STATIC ${PROJECT_SOURCE_DIR}/cmake/m2d_version.cpp)
target_link_libraries(m2d_static PUBLIC ${M2D_MODULE_TARGETS})
set_target_properties(m2d_static PROPERTIES OUTPUT_NAME m2d)
add_library(m2d_shared SHARED ${PROJECT_SOURCE_DIR}/cmake/m2d_version.cpp)
target_link_libraries(m2d_shared PRIVATE ${M2D_MODULE_TARGETS})
set_target_properties(m2d_shared PROPERTIES OUTPUT_NAME m2d VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
# libm2d.so exports the C API only (M2D_API in include/m2d.h): the modules are compiled with hidden
# visibility (m2d_module; static linking is unaffected), and cmake/libm2d.map also keeps the standard
# library's template instantiations (default visibility by its headers) local.
target_link_options(m2d_shared PRIVATE "LINKER:--version-script=${PROJECT_SOURCE_DIR}/cmake/libm2d.map")
set_property(TARGET m2d_shared APPEND PROPERTY LINK_DEPENDS ${PROJECT_SOURCE_DIR}/cmake/libm2d.map)
add_library(m2d INTERFACE)
target_link_libraries(m2d INTERFACE m2d_static)

add_subdirectory(tools)
add_subdirectory(bench)
add_subdirectory(server)
if(M2D_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

if(M2D_BUILD_TESTS)
  find_package(doctest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()

# ---- install: libm2d.so / libm2d.a, the C API headers, CMake package config, pkg-config ----
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS m2d_shared m2d_static
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES include/m2d.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(EXISTS ${PROJECT_SOURCE_DIR}/include/m2d.hpp)
  install(FILES include/m2d.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
configure_file(cmake/m2dConfig.cmake.in ${CMAKE_BINARY_DIR}/m2dConfig.cmake @ONLY)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/m2dConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/m2dConfig.cmake ${CMAKE_BINARY_DIR}/m2dConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/m2d)
configure_file(cmake/m2d.pc.in ${CMAKE_BINARY_DIR}/m2d.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/m2d.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(DIRECTORY ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/ DESTINATION ${CMAKE_INSTALL_BINDIR}
        USE_SOURCE_PERMISSIONS FILES_MATCHING PATTERN "m2d-*")
