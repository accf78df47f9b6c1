# The Python module `m2d` (pybind11 from Debian: pybind11-dev), built into build/python/ so that
#   PYTHONPATH=build/python /usr/bin/python3 -c "import m2d"
# works, and installed into Debian's Python path (lib/python3/dist-packages). It links the static
# engine, so it needs no libm2d.so at run time.
set(PYBIND11_FINDPYTHON ON)
if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)   # Debian's python, the one with numpy (README)
endif()
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "pybind11 not found (apt-get install pybind11-dev python3-dev): the Python module is not built")
  return()
endif()
# NO_EXTRAS: no LTO (linking the whole static engine with LTO takes minutes and gains nothing
# here: the hot code is the engine's, compiled already).
pybind11_add_module(m2d_python MODULE NO_EXTRAS m2d_python.cpp)
target_link_libraries(m2d_python PRIVATE m2d_static)
set_target_properties(m2d_python PROPERTIES OUTPUT_NAME m2d LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
if(M2D_SANITIZE OR M2D_BUILD_FUZZERS)
  # A sanitized extension cannot be loaded into an uninstrumented python; the sanitizer build
  # leaves it out (the Python tests then report that they were not run).
  set_target_properties(m2d_python PROPERTIES EXCLUDE_FROM_ALL ON)
else()
  install(TARGETS m2d_python LIBRARY DESTINATION lib/python3/dist-packages)
endif()
