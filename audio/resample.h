// Sample-rate conversion, streamed (chunks in, chunks out; memory bounded by the filter length).
//
// ResamplerKind::kaiser_best reproduces resampy 0.4.2 `resample(x, sr_in, sr_out,
// filter='kaiser_best')`, which librosa 0.9.2 `load(sr=22050)` uses: band-limited sinc
// interpolation (J. O. Smith) from a precomputed table of the right wing of a Kaiser-windowed
// sinc, 50 zero crossings, 2^13 table points per crossing, rolloff 0.917347, Kaiser beta 12.9846
// (the values resampy's filter file was built with; see docs/decisions/005-librosa-parity.md for how they were
// checked against the fixtures), linear interpolation between table points, the table scaled by
// sr_out/sr_in and stretched when downsampling. Output sample t sits at input time t*sr_in/sr_out;
// the input is zero outside [0, n). The output has floor(n*sr_out/sr_in) samples, like resampy;
// librosa then zero-pads to ceil(n*sr_out/sr_in) (analysis.cpp does that).
//
// When sr_out/sr_in reduces to p/q with p <= kMaxPhases, the weights of the p distinct output
// phases are computed once (exactly as resampy evaluates them) and each output is a dot product;
// otherwise every output interpolates the table itself (slow, exact).
//
// ResamplerKind::soxr uses libsoxr's "very high quality" setting: faster, not librosa's numbers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace m2d {

enum class ResamplerKind { kaiser_best, soxr };

const char* resampler_name(ResamplerKind kind);
// "kaiser_best" | "soxr"; throws Error(bad_argument) otherwise.
ResamplerKind parse_resampler(const std::string& name);

struct ResamplerConfig {
  int sample_rate_in = 44100;   // Hz, > 0
  int sample_rate_out = 22050;  // Hz, > 0
  ResamplerKind kind = ResamplerKind::kaiser_best;
  int threads = 1;              // OpenMP threads for kaiser_best dot products, >= 1
};

class Resampler {
 public:
  // Validates and builds the filter. Throws Error(bad_argument) on non-positive rates.
  explicit Resampler(const ResamplerConfig& config);
  ~Resampler();
  Resampler(const Resampler&) = delete;
  Resampler& operator=(const Resampler&) = delete;

  const ResamplerConfig& config() const { return config_; }
  // Feeds n input samples; appends every output sample that can already be computed to `dst`.
  void push(const float* src, size_t n, std::vector<float>& dst);
  // Ends the input; appends the remaining outputs, so that dst has received exactly
  // floor(n_in * sr_out / sr_in) samples in all. The resampler can't be pushed to afterwards.
  void finish(std::vector<float>& dst);
  int64_t input_samples() const { return n_in_; }

 private:
  struct Kaiser;
  struct Soxr;
  ResamplerConfig config_;
  std::unique_ptr<Kaiser> kaiser_;
  std::unique_ptr<Soxr> soxr_;
  int64_t n_in_ = 0;
  int64_t n_out_ = 0;
  bool finished_ = false;
};

// The whole signal at once (tests, small inputs): resampy's output length floor(n*out/in).
std::vector<float> resample(const float* src, size_t n, const ResamplerConfig& config);

}  // namespace m2d
