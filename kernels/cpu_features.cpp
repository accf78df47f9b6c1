// Compiled without ISA flags: this file must run on any x86-64.
#include "kernels/cpu_features.h"

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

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

// Bit e set: extension CpuExt(e) is usable (cpu_has).
unsigned detect_ext(Isa isa) {
  unsigned bits = 0;
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  if (isa == Isa::avx512 && M2D_HAS_AVX512BF16 && __builtin_cpu_supports("avx512bf16")) bits |= 1u << 0;
  if (isa == Isa::avx512 && M2D_HAS_AVX512VNNI && __builtin_cpu_supports("avx512vnni")) bits |= 1u << 1;
  // AVX-VNNI: CPUID leaf 7 sub-leaf 1, EAX bit 4, read directly (clang 14's
  // __builtin_cpu_supports has no name for it); the OS's YMM state is implied by isa >= avx2.
  unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (isa != Isa::scalar && __get_cpuid_count(7, 1, &eax, &ebx, &ecx, &edx) && (eax & (1u << 4))) bits |= 1u << 2;
#else
  (void)isa;
#endif
  if (const char* off = std::getenv("M2D_CPU_DISABLE")) {
    const std::string list = std::string(",") + off + ",";
    for (int e = 0; e < 3; ++e)
      if (list.find(std::string(",") + cpu_ext_name(CpuExt(e)) + ",") != std::string::npos) bits &= ~(1u << e);
  }
  return bits;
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

const char* cpu_ext_name(CpuExt ext) {
  switch (ext) {
    case CpuExt::avx512_bf16: return "avx512_bf16";
    case CpuExt::avx512_vnni: return "avx512_vnni";
    case CpuExt::avx_vnni: return "avx_vnni";
  }
  return "?";
}

bool cpu_has(CpuExt ext) {
  static std::once_flag once;
  static unsigned bits = 0;
  std::call_once(once, [] { bits = detect_ext(best_isa()); });
  return (bits >> static_cast<int>(ext)) & 1u;
}

}  // namespace m2d
