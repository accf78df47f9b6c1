#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "train/gemm.h"
#include "train/rng.h"

using namespace m2d::train;

namespace {

struct Case {
  Trans ta, tb;
  int m, n, k;
};

std::vector<float> randf(size_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.uniform(-1, 1));
  return v;
}

}  // namespace

TEST_CASE("gemm: every fp32 variant this CPU runs matches the double loops at tile edges") {
  MESSAGE("gemm<float> uses AVX-512: " << gemm_uses_avx512());
  for (GemmVariant v : {GemmVariant::avx512, GemmVariant::avx2, GemmVariant::portable}) {
  if (!gemm_variant_available(v)) {
    MESSAGE("skipped " << gemm_variant_name(v));
    continue;
  }
  CAPTURE(gemm_variant_name(v));
  for (Trans ta : {Trans::n, Trans::t})
    for (Trans tb : {Trans::n, Trans::t})
      for (int m : {1, 5, 6, 7, 8, 9, 13, 17})
        for (int n : {1, 7, 8, 9, 15, 16, 17, 32, 33, 65})
          for (int k : {1, 5, 64}) {
            const Case cs{ta, tb, m, n, k};
            const int lda = (ta == Trans::n ? k : m) + 3, ldb = (tb == Trans::n ? n : k) + 2, ldc = n + 1;
            const size_t arows = ta == Trans::n ? m : k, brows = tb == Trans::n ? k : n;
            std::vector<float> a = randf(arows * lda, 1), b = randf(brows * ldb, 2), c = randf(m * ldc, 3);
            std::vector<double> ad(a.begin(), a.end()), bd(b.begin(), b.end()), cd(c.begin(), c.end());
            for (bool acc : {false, true}) {
              std::vector<float> cf = c;
              std::vector<double> cr = cd;
              gemm_f32_variant(v, ta, tb, m, n, k, a.data(), lda, b.data(), ldb, cf.data(), ldc, acc, 2);
              gemm_portable<double>(ta, tb, m, n, k, ad.data(), lda, bd.data(), ldb, cr.data(), ldc, acc, 1);
              double err = 0;
              for (int i = 0; i < m; ++i)
                for (int j = 0; j < n; ++j) err = std::max(err, std::fabs(cf[i * ldc + j] - cr[i * ldc + j]));
              // The padding column of C must be left alone.
              bool pad_intact = true;
              for (int i = 0; i < m; ++i) pad_intact &= cf[i * ldc + n] == c[i * ldc + n];
              CAPTURE(int(cs.ta)); CAPTURE(int(cs.tb)); CAPTURE(m); CAPTURE(n); CAPTURE(k); CAPTURE(acc);
              CHECK(err <= 1e-6 * (k + 1) * 4);
              CHECK(pad_intact);
            }
          }
  }
}

TEST_CASE("gemm: the result does not depend on the thread count (bit for bit)") {
  const int m = 70, n = 100, k = 300;
  std::vector<float> a = randf(m * k, 4), b = randf(k * n, 5);
  std::vector<float> c1(m * n), c2(m * n), c3(m * n);
  gemm<float>(Trans::n, Trans::n, m, n, k, a.data(), k, b.data(), n, c1.data(), n, false, 1);
  gemm<float>(Trans::n, Trans::n, m, n, k, a.data(), k, b.data(), n, c2.data(), n, false, 2);
  gemm<float>(Trans::n, Trans::n, m, n, k, a.data(), k, b.data(), n, c3.data(), n, false, 3);
  CHECK(c1 == c2);
  CHECK(c1 == c3);
}
