// Laplacian structural segmentation (McFee & Ellis 2014, "Analyzing song structure with spectral
// clustering", ISMIR), as librosa's gallery recipe "Laplacian segmentation" (0.9.2) runs it:
//   beat-synchronous features -> k-NN recurrence affinity (mutual, width 3) -> time-lag median
//   filter -> path affinity from successive feature steps -> A = mu*Rf + (1-mu)*R_path ->
//   normalised Laplacian -> smallest eigenvectors (Eigen) -> median filter over time -> row
//   normalisation -> seeded k-means++ -> a boundary where the label changes.
// Every stage is a function of its own so that each can be checked against the corpus fixtures
// (seg_R, seg_Rf, seg_path_sim, seg_A, seg_evecs_k, seg_X) with the fixture's own input.
// Matrices are Eigen column-major; a feature matrix is [dims x columns], one column per beat.
// Pure functions: no global state, deterministic for a given input (k-means uses its own seeded
// generator and runs single-threaded, so the thread count never changes a label).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Dense>

namespace m2d {

struct SegmentConfig {
  int n_types = 5;            // k, number of segment types, >= 1; 0 = automatic (eigengap in [k_min, k_max])
  int k_min = 2, k_max = 8;   // range of the automatic choice, 1 <= k_min <= k_max
  int rec_width = 3;          // recurrence: no links between columns closer than this, >= 1
  int rec_neighbors = 0;      // k-NN per column; 0 = librosa's 2*ceil(sqrt(n - 2*width + 1))
  int lag_median = 7;         // time-lag median filter length in columns, odd >= 1
  int evec_median = 9;        // median filter over time on the eigenvectors, odd >= 1
  int n_mfcc = 20;            // path features: MFCCs of the mel spectrogram (segment_song)
  int kmeans_restarts = 10;   // k-means++ initialisations, the lowest inertia wins, >= 1
  int kmeans_max_iter = 300;  // Lloyd iterations per restart, >= 1
  uint64_t seed = 0;          // k-means++ seed
  int max_columns = 1024;     // longer inputs are averaged over runs of consecutive columns down to at
                              // most this many (the eigendecomposition is cubic), >= 16
};

// Throws Error(bad_argument) naming the field when a value is out of its range.
void validate(const SegmentConfig& cfg);

enum class SyncAggregate { mean, median };

// librosa.util.sync(data, frames, aggregate, pad=True): column j aggregates the frames
// [b_{j-1}, b_j) of `features` ([dims x n_frames]), where b is `frames` clipped to [0, n_frames]
// with 0 and n_frames added and duplicates removed. n_beats distinct interior beats give
// n_beats + 1 columns; column 0 holds the frames before the first beat.
Eigen::MatrixXf beat_sync(const Eigen::MatrixXf& features, const std::vector<int>& frames,
                          SyncAggregate aggregate);

// librosa.segment.recurrence_matrix(features, width, k, mode="affinity", sym=True): mutual
// k-nearest neighbours (Euclidean) at least `width` columns apart, weighted exp(-d / bandwidth)
// with bandwidth = the median over columns of the distance to the farthest kept neighbour.
// `k` 0 = librosa's default. Result [n x n], symmetric, zero diagonal.
Eigen::MatrixXf recurrence_affinity(const Eigen::MatrixXf& features, int width, int k);

// librosa.segment.timelag_filter(scipy.ndimage.median_filter)(rec, size=(1, size)): a median
// filter along time in the zero-padded lag domain (rows: lag 0..2n-1), mode "reflect".
Eigen::MatrixXf timelag_median(const Eigen::MatrixXf& rec, int size);

// Path similarity between successive columns: exp(-|x_{j+1} - x_j|^2 / sigma), sigma the median
// squared step (returned through `sigma` when not null). Result has n - 1 entries.
Eigen::VectorXf path_similarity(const Eigen::MatrixXf& features, float* sigma = nullptr);

// A = mu*rf + (1-mu)*R_path with R_path the path similarities on the first off-diagonals and mu
// balancing the two degree vectors (McFee & Ellis eq. 7); `mu` returned when not null.
Eigen::MatrixXf combine_affinity(const Eigen::MatrixXf& rf, const Eigen::VectorXf& path_sim,
                                 float* mu = nullptr);

struct SpectralEmbedding {
  Eigen::VectorXd evals;  // ascending eigenvalues of the normalised Laplacian
  Eigen::MatrixXd evecs;  // [n x n], column c belongs to evals[c]
};
// scipy.sparse.csgraph.laplacian(a, normed=True) (diagonal of `a` ignored, isolated nodes get a
// zero row) and its full eigendecomposition (Eigen::SelfAdjointEigenSolver, double).
SpectralEmbedding laplacian_eigen(const Eigen::MatrixXf& a);

// The first k eigenvectors, each median-filtered over time (size `median`, mode "reflect"),
// then every row divided by its norm (rows of norm 0 stay 0). Result [n x k].
Eigen::MatrixXf spectral_features(const SpectralEmbedding& emb, int k, int median);

// Lloyd's k-means on the rows of `x` with k-means++ seeding (greedy, 2 + ln k local trials, as
// scikit-learn); the restart with the lowest inertia wins. Labels are renumbered in order of
// first appearance, so equal clusterings give equal labels. k is clamped to the number of rows.
std::vector<int> kmeans_rows(const Eigen::MatrixXf& x, int k, uint64_t seed, int restarts,
                             int max_iter);

// Number of segment types from the eigengap: the k in [k_min, k_max] maximising
// evals[k] - evals[k-1] (the k smallest eigenvalues are near 0 for k weakly connected parts).
int choose_n_types(const Eigen::VectorXd& evals, int k_min, int k_max);

struct Segmentation {
  std::vector<int> labels;        // per beat-synchronous column
  std::vector<int> starts;        // columns where a segment starts (0 first), ascending
  int n_types = 0;                // k used (after the automatic choice and clamping)
  float mu = 0, sigma = 0;        // the recurrence/path balance and the path bandwidth
};

// The whole recipe from beat-synchronous recurrence features (CQT in the gallery; m2d uses the
// mel dB spectrogram) and path features (MFCC), both [dims x n] with the same n. n < 2 gives a
// single segment of type 0. More than max_columns columns are first averaged in groups of
// ceil(n / max_columns) and the labels spread back. Throws Error(bad_argument) when the column
// counts differ.
Segmentation segment_laplacian(const Eigen::MatrixXf& rec_features,
                               const Eigen::MatrixXf& path_features, const SegmentConfig& cfg);

// MFCCs as librosa.feature.mfcc(S=power_to_db(mel_power)): power_to_db with ref 1, amin 1e-10,
// top_db 80, then DCT-II (orthonormal) over the mel axis, the first n_mfcc rows.
// mel_power is [n_mels x n_frames].
Eigen::MatrixXf mfcc_from_mel(const Eigen::MatrixXf& mel_power, int n_mfcc);

// m2d's structure front end: recurrence on the beat-synchronous (median) mel spectrogram in dB
// (ref max, top_db 80), path on beat-synchronous (mean) MFCCs. `beat_frames` are STFT frame
// indices; the result's columns are those of beat_sync (column j >= 1 starts at beat j-1).
Segmentation segment_song(const Eigen::MatrixXf& mel_power, const std::vector<int>& beat_frames,
                          const SegmentConfig& cfg);

}  // namespace m2d
