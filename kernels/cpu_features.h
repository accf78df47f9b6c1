// Which instruction sets this CPU runs, detected once (CPUID via the compiler's builtins) and
// immutable afterwards: the one piece of process-wide state the engine has.
// M2D_MAX_ISA=scalar|avx2|avx512 in the environment caps what is reported, so that AVX2 and the
// scalar reference can be exercised on an AVX-512 machine.
// The low-precision extensions (AVX-512 BF16, AVX-512 VNNI, AVX-VNNI) are reported beside the
// ISA level, never instead of it: they need the AVX-512 level (AVX-VNNI: AVX2), so M2D_MAX_ISA
// below that turns them off too, and M2D_CPU_DISABLE=avx512_bf16,avx512_vnni,avx_vnni (any
// comma-separated subset) turns off single ones, to exercise the fallbacks (docs/precision.md).
#pragma once

namespace m2d {

enum class Isa : int { scalar = 0, avx2 = 1, avx512 = 2 };

const char* isa_name(Isa isa);
// Parses "scalar" | "avx2" | "avx512"; throws Error(bad_argument) otherwise.
Isa parse_isa(const char* text);

// The best ISA this CPU supports (AVX2 means AVX2+FMA+F16C; AVX-512 means F+BW+DQ+VL) and this
// build compiled, capped by M2D_MAX_ISA.
Isa best_isa();
// True when code for `isa` may run here (isa <= best_isa()).
bool cpu_supports(Isa isa);

enum class CpuExt : int { avx512_bf16 = 0, avx512_vnni = 1, avx_vnni = 2 };
const char* cpu_ext_name(CpuExt ext);  // "avx512_bf16", "avx512_vnni", "avx_vnni"
// True when this CPU has `ext`, this build compiled its kernels (AVX-VNNI: reported only), the
// ISA level it needs is within best_isa(), and M2D_CPU_DISABLE does not name it.
bool cpu_has(CpuExt ext);

}  // namespace m2d
