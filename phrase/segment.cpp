// Laplacian structural segmentation; see segment.h. Checked stage by stage against the librosa
// 0.9.2 fixtures of the corpus (tests/phrase/test_segment.cpp).
#include "phrase/segment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "segment: " + what);
}

// scipy.ndimage "reflect" (half-sample symmetric): -1 -> 0, n -> n-1.
int reflect_index(int i, int n) {
  if (n == 1) return 0;
  const int period = 2 * n;
  i %= period;
  if (i < 0) i += period;
  return i < n ? i : period - 1 - i;
}

// Odd-size median filter of src[0..n) (stride `stride`), reflect borders, into dst (same stride).
template <class T>
void median_filter_1d(const T* src, int n, int stride, int size, T* dst, std::vector<T>& win) {
  const int half = size / 2;
  win.resize(size);
  for (int i = 0; i < n; ++i) {
    for (int o = -half; o <= half; ++o) win[o + half] = src[reflect_index(i + o, n) * stride];
    std::nth_element(win.begin(), win.begin() + half, win.end());
    dst[i * stride] = win[half];
  }
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  double hi = v[m];
  if (v.size() % 2) return hi;
  double lo = *std::max_element(v.begin(), v.begin() + m);
  return 0.5 * (lo + hi);
}

// splitmix64: a tiny generator whose output is the same on every platform, unlike the
// distributions of <random>.
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return (next() >> 11) * (1.0 / 9007199254740992.0); }
};

}  // namespace

void validate(const SegmentConfig& c) {
  require(c.n_types >= 0, "n_types = " + std::to_string(c.n_types) + " must be >= 0 (0 = automatic)");
  require(c.k_min >= 1 && c.k_min <= c.k_max,
          "k_min = " + std::to_string(c.k_min) + ", k_max = " + std::to_string(c.k_max) +
              " must satisfy 1 <= k_min <= k_max");
  require(c.rec_width >= 1, "rec_width = " + std::to_string(c.rec_width) + " must be >= 1");
  require(c.rec_neighbors >= 0, "rec_neighbors = " + std::to_string(c.rec_neighbors) + " must be >= 0");
  require(c.lag_median >= 1 && c.lag_median % 2 == 1,
          "lag_median = " + std::to_string(c.lag_median) + " must be odd and >= 1");
  require(c.evec_median >= 1 && c.evec_median % 2 == 1,
          "evec_median = " + std::to_string(c.evec_median) + " must be odd and >= 1");
  require(c.n_mfcc >= 1, "n_mfcc = " + std::to_string(c.n_mfcc) + " must be >= 1");
  require(c.kmeans_restarts >= 1, "kmeans_restarts = " + std::to_string(c.kmeans_restarts) + " must be >= 1");
  require(c.kmeans_max_iter >= 1, "kmeans_max_iter = " + std::to_string(c.kmeans_max_iter) + " must be >= 1");
  require(c.max_columns >= 16, "max_columns = " + std::to_string(c.max_columns) + " must be >= 16");
}

Eigen::MatrixXf beat_sync(const Eigen::MatrixXf& features, const std::vector<int>& frames,
                          SyncAggregate aggregate) {
  const int n = static_cast<int>(features.cols());
  std::vector<int> b = {0, n};
  for (int f : frames) b.push_back(std::clamp(f, 0, n));
  std::sort(b.begin(), b.end());
  b.erase(std::unique(b.begin(), b.end()), b.end());
  const int cols = std::max(0, static_cast<int>(b.size()) - 1);
  Eigen::MatrixXf out = Eigen::MatrixXf::Zero(features.rows(), cols);
  std::vector<double> buf;
  for (int j = 0; j < cols; ++j) {
    const int a = b[j], e = b[j + 1];
    for (int r = 0; r < features.rows(); ++r) {
      if (aggregate == SyncAggregate::mean) {
        double s = 0;
        for (int t = a; t < e; ++t) s += features(r, t);
        out(r, j) = static_cast<float>(s / (e - a));
      } else {
        buf.clear();
        for (int t = a; t < e; ++t) buf.push_back(features(r, t));
        out(r, j) = static_cast<float>(median_of(buf));
      }
    }
  }
  return out;
}

Eigen::MatrixXf recurrence_affinity(const Eigen::MatrixXf& features, int width, int k) {
  const int n = static_cast<int>(features.cols());
  require(width >= 1 && width <= n, "recurrence width = " + std::to_string(width) +
                                        " must be within [1, " + std::to_string(n) + "] columns");
  if (k <= 0) k = n > 2 * width + 1 ? 2 * static_cast<int>(std::ceil(std::sqrt(n - 2.0 * width + 1))) : 2;
  const Eigen::MatrixXd x = features.cast<double>();
  Eigen::MatrixXd dist(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = i; j < n; ++j) dist(i, j) = dist(j, i) = (x.col(i) - x.col(j)).norm();
  // knn(i, j): j is among i's k nearest at least `width` away. A zero distance is no link, as in
  // librosa, whose sparse k-NN graph cannot store it.
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> knn =
      Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>::Constant(n, n, false);
  std::vector<int> cand;
  const int n_search = std::min(n - 1, k + 2 * width);
  for (int i = 0; i < n; ++i) {
    cand.clear();
    for (int j = 0; j < n; ++j)
      if (j != i) cand.push_back(j);
    // librosa searches the k + 2*width nearest, then drops those within `width`.
    std::stable_sort(cand.begin(), cand.end(), [&](int a, int b) { return dist(i, a) < dist(i, b); });
    cand.resize(n_search);
    int kept = 0;
    for (int j : cand) {
      if (std::abs(i - j) < width || dist(i, j) == 0) continue;
      if (kept++ >= k) break;
      knn(i, j) = true;
    }
  }
  Eigen::MatrixXf rec = Eigen::MatrixXf::Zero(n, n);
  std::vector<double> row_max;
  for (int i = 0; i < n; ++i) {
    double m = 0;
    for (int j = 0; j < n; ++j)
      if (knn(i, j) && knn(j, i)) m = std::max(m, dist(i, j));
    if (m > 0) row_max.push_back(m);
  }
  const double bandwidth = median_of(row_max);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (knn(i, j) && knn(j, i)) rec(i, j) = static_cast<float>(std::exp(-dist(i, j) / bandwidth));
  return rec;
}

Eigen::MatrixXf timelag_median(const Eigen::MatrixXf& rec, int size) {
  const int n = static_cast<int>(rec.rows());
  require(rec.cols() == n, "time-lag filter needs a square matrix");
  require(size >= 1 && size % 2 == 1, "time-lag median size = " + std::to_string(size) + " must be odd");
  // lag[l, j] = rec_padded[(l + j) mod 2n, j], rows n..2n-1 of rec_padded are zero; the filter
  // runs along j for each lag, and rec[i, j] reads back lag[(i - j) mod 2n, j].
  const int m = 2 * n;
  std::vector<float> lag(n), out(n), win;
  Eigen::MatrixXf res = Eigen::MatrixXf::Zero(n, n);
  for (int l = 0; l < m; ++l) {
    for (int j = 0; j < n; ++j) {
      const int i = (l + j) % m;
      lag[j] = i < n ? rec(i, j) : 0.f;
    }
    median_filter_1d(lag.data(), n, 1, size, out.data(), win);
    for (int j = 0; j < n; ++j) {
      const int i = (l + j) % m;
      if (i < n) res(i, j) = out[j];
    }
  }
  return res;
}

Eigen::VectorXf path_similarity(const Eigen::MatrixXf& features, float* sigma) {
  const int n = static_cast<int>(features.cols());
  if (n < 2) {
    if (sigma) *sigma = 0;
    return Eigen::VectorXf();
  }
  std::vector<double> step(n - 1);
  for (int j = 0; j + 1 < n; ++j)
    step[j] = (features.col(j + 1).cast<double>() - features.col(j).cast<double>()).squaredNorm();
  double s = median_of(step);
  if (sigma) *sigma = static_cast<float>(s);
  // A constant signal has no step at all; every path link is then equally strong.
  if (!(s > 0)) s = 1;
  Eigen::VectorXf p(n - 1);
  for (int j = 0; j + 1 < n; ++j) p[j] = static_cast<float>(std::exp(-step[j] / s));
  return p;
}

Eigen::MatrixXf combine_affinity(const Eigen::MatrixXf& rf, const Eigen::VectorXf& path_sim, float* mu) {
  const int n = static_cast<int>(rf.rows());
  require(rf.cols() == n && path_sim.size() == std::max(0, n - 1),
          "combine_affinity: recurrence is " + std::to_string(rf.rows()) + "x" + std::to_string(rf.cols()) +
              ", path has " + std::to_string(path_sim.size()) + " steps (needs n-1)");
  Eigen::VectorXd deg_path = Eigen::VectorXd::Zero(n);
  for (int j = 0; j + 1 < n; ++j) {
    deg_path[j] += path_sim[j];
    deg_path[j + 1] += path_sim[j];
  }
  const Eigen::VectorXd deg_rec = rf.cast<double>().rowwise().sum();
  const Eigen::VectorXd tot = deg_path + deg_rec;
  const double den = tot.squaredNorm();
  const double m = den > 0 ? deg_path.dot(tot) / den : 0.5;
  if (mu) *mu = static_cast<float>(m);
  Eigen::MatrixXf a = (static_cast<float>(m) * rf).eval();
  for (int j = 0; j + 1 < n; ++j) {
    a(j, j + 1) += static_cast<float>(1 - m) * path_sim[j];
    a(j + 1, j) += static_cast<float>(1 - m) * path_sim[j];
  }
  return a;
}

SpectralEmbedding laplacian_eigen(const Eigen::MatrixXf& a) {
  const int n = static_cast<int>(a.rows());
  require(a.cols() == n, "laplacian needs a square affinity");
  Eigen::MatrixXd m = a.cast<double>();
  m.diagonal().setZero();
  Eigen::VectorXd w = m.colwise().sum().transpose();
  Eigen::VectorXd d(n);
  for (int i = 0; i < n; ++i) d[i] = w[i] > 0 ? 1.0 / std::sqrt(w[i]) : 1.0;
  Eigen::MatrixXd lap = -(d.asDiagonal() * m * d.asDiagonal());
  for (int i = 0; i < n; ++i) lap(i, i) = w[i] > 0 ? 1.0 : 0.0;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(lap);
  if (es.info() != Eigen::Success) throw Error(Status::internal, "segment: eigensolver did not converge");
  return {es.eigenvalues(), es.eigenvectors()};
}

Eigen::MatrixXf spectral_features(const SpectralEmbedding& emb, int k, int median) {
  const int n = static_cast<int>(emb.evecs.rows());
  k = std::min<int>(k, static_cast<int>(emb.evecs.cols()));
  Eigen::MatrixXd f(n, k);
  std::vector<double> win;
  for (int c = 0; c < k; ++c) median_filter_1d(emb.evecs.col(c).data(), n, 1, median, f.col(c).data(), win);
  Eigen::MatrixXf x(n, k);
  for (int i = 0; i < n; ++i) {
    const double nr = f.row(i).norm();
    for (int c = 0; c < k; ++c) x(i, c) = nr > 0 ? static_cast<float>(f(i, c) / nr) : 0.f;
  }
  return x;
}

std::vector<int> kmeans_rows(const Eigen::MatrixXf& xf, int k, uint64_t seed, int restarts, int max_iter) {
  const int n = static_cast<int>(xf.rows()), dims = static_cast<int>(xf.cols());
  if (n == 0) return {};
  k = std::clamp(k, 1, n);
  const Eigen::MatrixXd x = xf.cast<double>();
  Rng rng{seed};
  std::vector<int> best;
  double best_inertia = std::numeric_limits<double>::infinity();
  const int trials = 2 + static_cast<int>(std::log(static_cast<double>(k)));
  std::vector<double> closest(n), cand_d(n), best_d(n);
  std::vector<int> labels(n);
  for (int r = 0; r < restarts; ++r) {
    Eigen::MatrixXd c(k, dims);
    c.row(0) = x.row(static_cast<int>(rng.uniform() * n) % n);
    for (int i = 0; i < n; ++i) closest[i] = (x.row(i) - c.row(0)).squaredNorm();
    for (int m = 1; m < k; ++m) {
      const double pot = std::accumulate(closest.begin(), closest.end(), 0.0);
      int best_cand = -1;
      double best_pot = std::numeric_limits<double>::infinity();
      for (int t = 0; t < trials; ++t) {
        // Draw proportionally to the squared distance to the nearest chosen centre.
        double u = rng.uniform() * pot, acc = 0;
        int pick = n - 1;
        for (int i = 0; i < n; ++i) {
          acc += closest[i];
          if (acc > u) { pick = i; break; }
        }
        double p = 0;
        for (int i = 0; i < n; ++i) {
          cand_d[i] = std::min(closest[i], (x.row(i) - x.row(pick)).squaredNorm());
          p += cand_d[i];
        }
        if (p < best_pot) { best_pot = p; best_cand = pick; best_d = cand_d; }
      }
      c.row(m) = x.row(best_cand);
      closest = best_d;
    }
    double inertia = 0;
    for (int it = 0; it < max_iter; ++it) {
      bool changed = it == 0;
      inertia = 0;
      for (int i = 0; i < n; ++i) {
        int bl = 0;
        double bd = std::numeric_limits<double>::infinity();
        for (int m = 0; m < k; ++m) {
          const double d = (x.row(i) - c.row(m)).squaredNorm();
          if (d < bd) { bd = d; bl = m; }
        }
        if (labels[i] != bl) changed = true;
        labels[i] = bl;
        inertia += bd;
      }
      if (!changed) break;
      Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(k, dims);
      std::vector<int> count(k, 0);
      for (int i = 0; i < n; ++i) { sum.row(labels[i]) += x.row(i); ++count[labels[i]]; }
      for (int m = 0; m < k; ++m)
        if (count[m] > 0) c.row(m) = sum.row(m) / count[m];  // an empty cluster keeps its centre
    }
    if (inertia < best_inertia) { best_inertia = inertia; best = labels; }
  }
  std::vector<int> remap(k, -1);
  int next = 0;
  for (int& l : best) {
    if (remap[l] < 0) remap[l] = next++;
    l = remap[l];
  }
  return best;
}

int choose_n_types(const Eigen::VectorXd& evals, int k_min, int k_max) {
  const int n = static_cast<int>(evals.size());
  k_max = std::min(k_max, n - 1);
  if (k_max < k_min) return std::max(1, std::min(k_min, n));
  int best = k_min;
  double gap = -1;
  for (int k = k_min; k <= k_max; ++k) {
    const double g = evals[k] - evals[k - 1];
    if (g > gap) { gap = g; best = k; }
  }
  return best;
}

Segmentation segment_laplacian(const Eigen::MatrixXf& rec_features, const Eigen::MatrixXf& path_features,
                               const SegmentConfig& cfg) {
  validate(cfg);
  const int n = static_cast<int>(rec_features.cols());
  require(path_features.cols() == n, "recurrence features have " + std::to_string(n) +
                                         " columns, path features " + std::to_string(path_features.cols()));
  if (n > cfg.max_columns) {
    // Averaging runs of g columns keeps the structure (sections last many beats) and bounds the
    // n x n matrices and the O(n^3) eigendecomposition of a very long input.
    const int g = (n + cfg.max_columns - 1) / cfg.max_columns;
    const int m = (n + g - 1) / g;
    Eigen::MatrixXf rf(rec_features.rows(), m), pf(path_features.rows(), m);
    for (int j = 0; j < m; ++j) {
      const int a = j * g, len = std::min(g, n - a);
      rf.col(j) = rec_features.middleCols(a, len).rowwise().mean();
      pf.col(j) = path_features.middleCols(a, len).rowwise().mean();
    }
    Segmentation coarse = segment_laplacian(rf, pf, cfg);
    Segmentation s = coarse;
    s.labels.resize(n);
    for (int j = 0; j < n; ++j) s.labels[j] = coarse.labels[j / g];
    s.starts = {0};
    for (int j = 1; j < n; ++j)
      if (s.labels[j] != s.labels[j - 1]) s.starts.push_back(j);
    return s;
  }
  Segmentation s;
  if (n < 2 || n < cfg.rec_width + 1) {
    s.labels.assign(n, 0);
    if (n > 0) s.starts = {0};
    s.n_types = n > 0 ? 1 : 0;
    return s;
  }
  const Eigen::MatrixXf rec = recurrence_affinity(rec_features, cfg.rec_width, cfg.rec_neighbors);
  const Eigen::MatrixXf rf = timelag_median(rec, cfg.lag_median);
  const Eigen::VectorXf path = path_similarity(path_features, &s.sigma);
  const Eigen::MatrixXf a = combine_affinity(rf, path, &s.mu);
  const SpectralEmbedding emb = laplacian_eigen(a);
  int k = cfg.n_types > 0 ? cfg.n_types : choose_n_types(emb.evals, cfg.k_min, cfg.k_max);
  k = std::clamp(k, 1, n);
  const Eigen::MatrixXf x = spectral_features(emb, k, cfg.evec_median);
  s.labels = kmeans_rows(x, k, cfg.seed, cfg.kmeans_restarts, cfg.kmeans_max_iter);
  s.n_types = k;
  s.starts = {0};
  for (int j = 1; j < n; ++j)
    if (s.labels[j] != s.labels[j - 1]) s.starts.push_back(j);
  return s;
}

Eigen::MatrixXf mfcc_from_mel(const Eigen::MatrixXf& mel_power, int n_mfcc) {
  const int n_mels = static_cast<int>(mel_power.rows()), t = static_cast<int>(mel_power.cols());
  require(n_mfcc >= 1 && n_mfcc <= n_mels, "n_mfcc = " + std::to_string(n_mfcc) + " must be within [1, " +
                                               std::to_string(n_mels) + "]");
  constexpr double amin = 1e-10, top_db = 80;
  Eigen::MatrixXd db(n_mels, t);
  double mx = -std::numeric_limits<double>::infinity();
  for (int j = 0; j < t; ++j)
    for (int m = 0; m < n_mels; ++m) {
      db(m, j) = 10 * std::log10(std::max<double>(amin, mel_power(m, j)));
      mx = std::max(mx, db(m, j));
    }
  if (t > 0) db = db.array().max(mx - top_db);
  // DCT-II, orthonormal: basis[k][m] = sqrt(2/N) cos(pi k (2m+1) / 2N), row 0 scaled by 1/sqrt(2).
  Eigen::MatrixXd basis(n_mfcc, n_mels);
  for (int k = 0; k < n_mfcc; ++k)
    for (int m = 0; m < n_mels; ++m)
      basis(k, m) = std::sqrt(2.0 / n_mels) * std::cos(M_PI * k * (2 * m + 1) / (2.0 * n_mels)) *
                    (k == 0 ? std::sqrt(0.5) : 1.0);
  return (basis * db).cast<float>();
}

Segmentation segment_song(const Eigen::MatrixXf& mel_power, const std::vector<int>& beat_frames,
                          const SegmentConfig& cfg) {
  validate(cfg);
  constexpr double amin = 1e-10, top_db = 80;
  const double mx = mel_power.size() ? std::max<double>(amin, mel_power.maxCoeff()) : amin;
  const double ref_db = 10 * std::log10(mx);
  Eigen::MatrixXf db = mel_power.unaryExpr([&](float v) {
    return static_cast<float>(std::max(10 * std::log10(std::max<double>(amin, v)) - ref_db, -top_db));
  });
  const Eigen::MatrixXf rec_sync = beat_sync(db, beat_frames, SyncAggregate::median);
  const Eigen::MatrixXf path_sync = beat_sync(mfcc_from_mel(mel_power, cfg.n_mfcc), beat_frames, SyncAggregate::mean);
  return segment_laplacian(rec_sync, path_sync, cfg);
}

}  // namespace m2d
