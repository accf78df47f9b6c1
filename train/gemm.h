// Dense row-major matrix products for predictor training: C (+)= op(A) · op(B).
// op(A) is m×k, op(B) is k×n, C is m×n with leading dimension ldc. Trans::t means the operand
// is stored transposed (A as k×m with lda, B as n×k with ldb).
// Every C element is one thread's sum over k in ascending order (no split-k, no atomics), so the
// result does not depend on the thread count. The fp32 fast path (AVX-512, picked at run time)
// differs from the portable loops only by FMA rounding; gemm<double> is the tests' yardstick.
#pragma once

#include <cstddef>

namespace m2d {
namespace train {

enum class Trans { n, t };

// `accumulate`: C += op(A)·op(B), else C = op(A)·op(B). `threads` >= 1.
template <class T>
void gemm(Trans ta, Trans tb, int m, int n, int k, const T* a, int lda, const T* b, int ldb, T* c, int ldc,
          bool accumulate, int threads);

// The portable loops, whatever the CPU (exposed so the fast path can be compared with it).
template <class T>
void gemm_portable(Trans ta, Trans tb, int m, int n, int k, const T* a, int lda, const T* b, int ldb, T* c,
                   int ldc, bool accumulate, int threads);

// True when gemm<float> takes the AVX-512 path on this CPU (and build, and M2D_MAX_ISA).
bool gemm_uses_avx512();

// The fp32 variants, fastest first: "avx512", "avx2", "portable". gemm<float> takes the first
// the CPU runs; gemm_f32_variant runs a named one (tests compare each with the reference).
enum class GemmVariant { avx512, avx2, portable };
const char* gemm_variant_name(GemmVariant v);
bool gemm_variant_available(GemmVariant v);  // compiled in and supported by this CPU
void gemm_f32_variant(GemmVariant v, Trans ta, Trans tb, int m, int n, int k, const float* a, int lda,
                      const float* b, int ldb, float* c, int ldc, bool accumulate, int threads);

}  // namespace train
}  // namespace m2d
