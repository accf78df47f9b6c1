#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "common/error.h"
#include "phrase/segment.h"
#include "tests/phrase/fixture.h"

using m2d_test::extract;
using m2d_test::load_ints;
using m2d_test::load_matrix;

namespace {

const std::vector<std::string> kClips = {"midi_city_blues", "midi_say_what", "supertux_chipdisko",
                                         "lincity_pronobozo", "etr_race1", "edge_hires_96k"};
const std::vector<std::string> kKeys = {"seg_Csync", "seg_Msync", "seg_R", "seg_Rf", "seg_path_sim", "seg_A",
                                        "seg_evals", "seg_evecs_k", "seg_X", "seg_ids", "seg_bound_beats",
                                        "S", "seg_beats"};

float max_abs_diff(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  REQUIRE(a.rows() == b.rows());
  REQUIRE(a.cols() == b.cols());
  return (a - b).cwiseAbs().maxCoeff();
}

// Share of `est` boundaries within `tol` columns of a `ref` one, and vice versa (F-measure).
double boundary_f(const std::vector<int>& ref, const std::vector<int>& est, int tol) {
  auto hits = [&](const std::vector<int>& a, const std::vector<int>& b) {
    int h = 0;
    for (int x : a)
      for (int y : b)
        if (std::abs(x - y) <= tol) { ++h; break; }
    return h;
  };
  if (ref.empty() || est.empty()) return 0;
  const double p = double(hits(est, ref)) / est.size(), r = double(hits(ref, est)) / ref.size();
  return p + r > 0 ? 2 * p * r / (p + r) : 0;
}

}  // namespace

TEST_SUITE("phrase") {
TEST_CASE("segment: every stage matches librosa's fixtures on their own inputs") {
  for (const std::string& clip : kClips) {
    CAPTURE(clip);
    const std::string dir = extract(clip, kKeys);
    // Fixture matrices are [beats x beats] and [dims x beats]: the same orientation as ours.
    const Eigen::MatrixXf csync = load_matrix(dir, "seg_Csync"), msync = load_matrix(dir, "seg_Msync");
    const Eigen::MatrixXf r_ref = load_matrix(dir, "seg_R"), rf_ref = load_matrix(dir, "seg_Rf");
    const Eigen::MatrixXf a_ref = load_matrix(dir, "seg_A");

    const Eigen::MatrixXf r = m2d::recurrence_affinity(csync, 3, 0);
    CHECK(max_abs_diff(r, r_ref) < 1e-4f);
    const Eigen::MatrixXf rf = m2d::timelag_median(r_ref, 7);
    CHECK(max_abs_diff(rf, rf_ref) < 1e-6f);
    const Eigen::VectorXf path = m2d::path_similarity(msync);
    CHECK(max_abs_diff(path, load_matrix(dir, "seg_path_sim")) < 1e-4f);
    const Eigen::MatrixXf a = m2d::combine_affinity(rf_ref, load_matrix(dir, "seg_path_sim"));
    CHECK(max_abs_diff(a, a_ref) < 1e-5f);

    const m2d::SpectralEmbedding emb = m2d::laplacian_eigen(a_ref);
    const Eigen::MatrixXf evals_ref = load_matrix(dir, "seg_evals");
    CHECK(max_abs_diff(emb.evals.head(evals_ref.rows()).cast<float>(), evals_ref) < 1e-4f);
    // Eigenvectors have an arbitrary sign per column; compare after aligning signs. Columns whose
    // eigenvalue is nearly repeated are a rotation away from each other, so check only clear ones.
    const Eigen::MatrixXf x = m2d::spectral_features(emb, 5, 9), x_ref = load_matrix(dir, "seg_X");
    int compared = 0;
    for (int c = 0; c < 5; ++c) {
      const double gap_lo = c == 0 ? 1 : emb.evals[c] - emb.evals[c - 1];
      const double gap_hi = emb.evals[c + 1] - emb.evals[c];
      if (std::min(gap_lo, gap_hi) < 1e-3) continue;
      const float s = (x.col(c).dot(x_ref.col(c)) < 0) ? -1.f : 1.f;
      CHECK((s * x.col(c) - x_ref.col(c)).cwiseAbs().maxCoeff() < 2e-3f);
      ++compared;
    }
    MESSAGE(clip << ": " << compared << " of 5 eigenvector columns compared");

    // k-means: another initialisation than scikit-learn's, so compare boundaries with a tolerance.
    const std::vector<int> ids = m2d::kmeans_rows(x_ref, 5, 0, 10, 300);
    std::vector<int> starts;
    for (size_t j = 1; j < ids.size(); ++j)
      if (ids[j] != ids[j - 1]) starts.push_back(static_cast<int>(j));
    const std::vector<int> ref_ids = load_ints(dir, "seg_ids");
    std::vector<int> ref_starts;
    for (size_t j = 1; j < ref_ids.size(); ++j)
      if (ref_ids[j] != ref_ids[j - 1]) ref_starts.push_back(static_cast<int>(j));
    const double f = boundary_f(ref_starts, starts, 1);
    MESSAGE(clip << ": k-means boundary F (+-1 beat) on the fixture's X = " << f);
    CHECK(f >= 0.75);
  }
}

TEST_CASE("segment: m2d's mel features against the fixture boundaries") {
  double sum_f = 0;
  for (const std::string& clip : kClips) {
    CAPTURE(clip);
    const std::string dir = extract(clip, kKeys);
    const Eigen::MatrixXf s = load_matrix(dir, "S");
    const std::vector<int> beats = load_ints(dir, "seg_beats");
    const m2d::Segmentation seg = m2d::segment_song(s, beats, m2d::SegmentConfig{});
    const std::vector<int> ref_ids = load_ints(dir, "seg_ids");
    REQUIRE(seg.labels.size() == ref_ids.size());
    std::vector<int> ref_starts;
    for (size_t j = 1; j < ref_ids.size(); ++j)
      if (ref_ids[j] != ref_ids[j - 1]) ref_starts.push_back(static_cast<int>(j));
    std::vector<int> starts(seg.starts.begin() + 1, seg.starts.end());
    const double f = boundary_f(ref_starts, starts, 4);
    MESSAGE(clip << ": mel-feature boundaries F (+-4 beats) vs CQT fixture = " << f);
    sum_f += f;
  }
  CHECK(sum_f / kClips.size() >= 0.4);
}

TEST_CASE("segment: deterministic and k is an option") {
  const std::string dir = extract("midi_city_blues", kKeys);
  const Eigen::MatrixXf s = load_matrix(dir, "S");
  const std::vector<int> beats = load_ints(dir, "seg_beats");
  m2d::SegmentConfig cfg;
  const m2d::Segmentation a = m2d::segment_song(s, beats, cfg), b = m2d::segment_song(s, beats, cfg);
  CHECK(a.labels == b.labels);
  cfg.n_types = 3;
  const m2d::Segmentation c = m2d::segment_song(s, beats, cfg);
  CHECK(c.n_types == 3);
  CHECK(*std::max_element(c.labels.begin(), c.labels.end()) <= 2);
  cfg.n_types = 0;
  const m2d::Segmentation d = m2d::segment_song(s, beats, cfg);
  CHECK(d.n_types >= cfg.k_min);
  CHECK(d.n_types <= cfg.k_max);
  cfg.lag_median = 4;
  CHECK_THROWS_AS(m2d::segment_song(s, beats, cfg), m2d::Error);
}

TEST_CASE("segment: a very long input is segmented on averaged columns") {
  // Three sections of 1000 columns each, repeated features with noise.
  Eigen::MatrixXf f(6, 3000);
  for (int j = 0; j < 3000; ++j)
    for (int r = 0; r < 6; ++r) f(r, j) = static_cast<float>((j / 1000 == r % 3) * 5.0 + 0.3 * std::sin(j * 1.7 + r * 3.1));
  m2d::SegmentConfig cfg;
  cfg.n_types = 3;
  cfg.max_columns = 300;
  const m2d::Segmentation s = m2d::segment_laplacian(f, f, cfg);
  REQUIRE(s.labels.size() == 3000u);
  CHECK(s.labels[500] != s.labels[1500]);
  CHECK(s.labels[1500] != s.labels[2500]);
  for (int b : s.starts) CHECK(b % 10 == 0);  // group boundaries only (g = 10)
}

TEST_CASE("segment: tiny inputs give one segment") {
  Eigen::MatrixXf f = Eigen::MatrixXf::Random(4, 2);
  const m2d::Segmentation s = m2d::segment_laplacian(f, f, m2d::SegmentConfig{});
  CHECK(s.labels == std::vector<int>{0, 0});
  CHECK(s.starts == std::vector<int>{0});
}
}
