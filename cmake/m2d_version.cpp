// The library's version string (M2D_VERSION_STRING: CMake's project(VERSION), set on this file in
// the top-level CMakeLists.txt); also gives libm2d.a / libm2d.so a source of their own.
#include "common/version.h"

#ifndef M2D_VERSION_STRING
#error "M2D_VERSION_STRING must be defined by the build (CMakeLists.txt)"
#endif

namespace m2d {
const char* version_string() { return M2D_VERSION_STRING; }
}  // namespace m2d
