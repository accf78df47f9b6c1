// Compiled without ISA flags: this file must run on any x86-64.
#include "kernels/cpu_features.h"

#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

Isa detect() {
  Isa isa = Isa::scalar;
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  const bool avx512 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                      __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  if (avx2 && M2D_HAS_AVX2) isa = Isa::avx2;
  if (avx512 && M2D_HAS_AVX512) isa = Isa::avx512;
#endif
  if (const char* cap = std::getenv("M2D_MAX_ISA")) {
    Isa limit = Isa::avx512;
    if (!std::strcmp(cap, "scalar")) limit = Isa::scalar;
    else if (!std::strcmp(cap, "avx2")) limit = Isa::avx2;
    if (static_cast<int>(limit) < static_cast<int>(isa)) isa = limit;
  }
  return isa;
}

}  // namespace

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar: return "scalar";
    case Isa::avx2: return "avx2";
    case Isa::avx512: return "avx512";
  }
  return "scalar";
}

Isa parse_isa(const char* text) {
  if (!std::strcmp(text, "scalar")) return Isa::scalar;
  if (!std::strcmp(text, "avx2")) return Isa::avx2;
  if (!std::strcmp(text, "avx512")) return Isa::avx512;
  throw Error(Status::bad_argument, std::string("isa '") + text + "' is not one of scalar, avx2, avx512");
}

Isa best_isa() {
  static std::once_flag once;
  static Isa isa = Isa::scalar;
  std::call_once(once, [] { isa = detect(); });
  return isa;
}

bool cpu_supports(Isa isa) { return static_cast<int>(isa) <= static_cast<int>(best_isa()); }

}  // namespace m2d
