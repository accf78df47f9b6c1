// Which instruction sets this CPU runs, detected once (CPUID via the compiler's builtins) and
// immutable afterwards: the one piece of process-wide state the engine has.
// M2D_MAX_ISA=scalar|avx2|avx512 in the environment caps what is reported, so that AVX2 and the
// scalar reference can be exercised on an AVX-512 machine.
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

}  // namespace m2d
