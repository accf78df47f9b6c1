// Internal: the ISA-specific fp32 GEMM of train/gemm.cpp. Only gemm.cpp includes this.
#pragma once

#include <cstddef>

namespace m2d {
namespace train {

// C[m×n] (+)= op(A)[m×k] · B[k×n], B row-major with leading dimension ldb (contiguous columns).
// op(A)[i][p] = a[i*rsa + p*csa]. Tiles of 8 rows × 32 columns; column tails are masked, row
// tails take a shorter tile; tile t of `tiles` is computed by one thread in ascending p.
void gemm_f32_rowb_avx512(int m, int n, int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b,
                          ptrdiff_t ldb, float* c, ptrdiff_t ldc, bool accumulate, int threads);

// The same contract with AVX2+FMA, tiles of 6 rows × 16 columns.
void gemm_f32_rowb_avx2(int m, int n, int k, const float* a, ptrdiff_t rsa, ptrdiff_t csa, const float* b,
                        ptrdiff_t ldb, float* c, ptrdiff_t ldc, bool accumulate, int threads);

}  // namespace train
}  // namespace m2d
