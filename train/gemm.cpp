#include "train/gemm.h"

#include <vector>

#include "kernels/cpu_features.h"
#include "train/gemm_kernels.h"

namespace m2d {
namespace train {

template <class T>
void gemm_portable(Trans ta, Trans tb, int m, int n, int k, const T* a, int lda, const T* b, int ldb, T* c,
                   int ldc, bool accumulate, int threads) {
  const ptrdiff_t rsa = ta == Trans::n ? lda : 1, csa = ta == Trans::n ? 1 : lda;
  const ptrdiff_t rsb = tb == Trans::n ? ldb : 1, csb = tb == Trans::n ? 1 : ldb;
  // Row i of C is one thread's; the p loop is outside the j loop so the inner loop runs along
  // contiguous C (and B when it is not transposed), still summing each element in ascending p.
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1 && m > 1)
  for (int i = 0; i < m; ++i) {
    T* ci = c + static_cast<ptrdiff_t>(i) * ldc;
    if (!accumulate)
      for (int j = 0; j < n; ++j) ci[j] = T(0);
    for (int p = 0; p < k; ++p) {
      const T av = a[i * rsa + p * csa];
      const T* bp = b + p * rsb;
      for (int j = 0; j < n; ++j) ci[j] += av * bp[j * csb];
    }
  }
}

template <class T>
void gemm(Trans ta, Trans tb, int m, int n, int k, const T* a, int lda, const T* b, int ldb, T* c, int ldc,
          bool accumulate, int threads) {
  gemm_portable(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, threads);
}

bool gemm_uses_avx512() { return gemm_variant_available(GemmVariant::avx512); }

const char* gemm_variant_name(GemmVariant v) {
  switch (v) {
    case GemmVariant::avx512: return "avx512";
    case GemmVariant::avx2: return "avx2";
    case GemmVariant::portable: return "portable";
  }
  return "portable";
}

bool gemm_variant_available(GemmVariant v) {
  switch (v) {
    case GemmVariant::avx512: return M2D_HAS_AVX512 && cpu_supports(Isa::avx512);
    case GemmVariant::avx2: return M2D_HAS_AVX2 && cpu_supports(Isa::avx2);
    case GemmVariant::portable: return true;
  }
  return false;
}

void gemm_f32_variant(GemmVariant v, Trans ta, Trans tb, int m, int n, int k, const float* a, int lda,
                      const float* b, int ldb, float* c, int ldc, bool accumulate, int threads) {
  if (m <= 0 || n <= 0) return;
  if (v == GemmVariant::portable || !gemm_variant_available(v)) {
    gemm_portable(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, threads);
    return;
  }
  const ptrdiff_t rsa = ta == Trans::n ? lda : 1, csa = ta == Trans::n ? 1 : lda;
  // The kernels want contiguous B columns: transpose once (callers on the hot path avoid this).
  std::vector<float> bt;
  const float* bb = b;
  ptrdiff_t ldbb = ldb;
  if (tb == Trans::t) {
    bt.resize(static_cast<size_t>(k) * n);
    for (int j = 0; j < n; ++j)
      for (int p = 0; p < k; ++p) bt[static_cast<size_t>(p) * n + j] = b[static_cast<ptrdiff_t>(j) * ldb + p];
    bb = bt.data();
    ldbb = n;
  }
#if M2D_HAS_AVX512
  if (v == GemmVariant::avx512) {
    gemm_f32_rowb_avx512(m, n, k, a, rsa, csa, bb, ldbb, c, ldc, accumulate, threads);
    return;
  }
#endif
#if M2D_HAS_AVX2
  if (v == GemmVariant::avx2) {
    gemm_f32_rowb_avx2(m, n, k, a, rsa, csa, bb, ldbb, c, ldc, accumulate, threads);
    return;
  }
#endif
  gemm_portable(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, threads);
}

template <>
void gemm<float>(Trans ta, Trans tb, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
                 float* c, int ldc, bool accumulate, int threads) {
  for (GemmVariant v : {GemmVariant::avx512, GemmVariant::avx2})
    if (gemm_variant_available(v)) {
      gemm_f32_variant(v, ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, threads);
      return;
    }
  gemm_portable(ta, tb, m, n, k, a, lda, b, ldb, c, ldc, accumulate, threads);
}

template void gemm<double>(Trans, Trans, int, int, int, const double*, int, const double*, int, double*, int, bool,
                           int);
template void gemm_portable<float>(Trans, Trans, int, int, int, const float*, int, const float*, int, float*, int,
                                   bool, int);
template void gemm_portable<double>(Trans, Trans, int, int, int, const double*, int, const double*, int, double*,
                                    int, bool, int);

}  // namespace train
}  // namespace m2d
