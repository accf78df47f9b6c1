// The library's version string; also gives libm2d.a / libm2d.so a source of their own.
namespace m2d {
const char* version_string() { return "0.1.0"; }
}  // namespace m2d
