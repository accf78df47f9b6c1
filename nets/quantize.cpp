// m2d-convert quantize (nets/quantize.h): three fp32 passes over the calibration phrases with a
// layer observer (nets/exec.h) on the fast backend, one thread:
//   1. per layer, the largest |x| of its input and whether any x < 0 (the zero point);
//   2. a 4096-bin histogram of |x| on [0, max], for the percentile: the activation scale;
//   3. per layer, its int8 output (the fp32 input quantised with that scale, the folded weights
//      quantised per output channel, the int8 kernels) against its fp32 output: the cosine that
//      decides whether the layer is stored int8. With search_range, each layer's output is
//      measured at several candidate ranges (percentiles, the maximum, the range of least expected
//      squared error) and the one of the highest cosine is kept: which clipping suits a layer
//      depends on its distribution's tail, and the output error is what the model feels.
// The file then stores each chosen layer's unfolded weight as i8 with its scales
// (weights_format.md, "int8 tensors"); BatchNorm stays in its tensors and folds into the
// per-channel scale at load. Per-channel symmetric quantisation commutes with BatchNorm's
// per-channel scale, so pass 3's folded weights are the stored ones up to the rounding of a scale.
#include "nets/quantize.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <regex>

#include "common/error.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "nets/layers.h"
#include "nets/model.h"
#include "nets/weight_file.h"

namespace m2d {
namespace {

constexpr int kBins = 4096;

struct FreeDeleter {
  void operator()(float* p) const { std::free(p); }
};
std::unique_ptr<float[], FreeDeleter> aligned_floats(size_t n) {
  return std::unique_ptr<float[], FreeDeleter>(static_cast<float*>(std::aligned_alloc(64, (n * 4 + 63) / 64 * 64 + 64)));
}

// One candidate activation range of a layer, measured in pass 3.
struct RangeCandidate {
  std::string label;  // "p99.99", "max", "mse"
  float scale = 0;
  std::vector<float> dequant;               // the panels' dequant at this scale
  double dot = 0, norm_q = 0, norm_f = 0;  // int8 output against fp32
  double cosine() const {
    return norm_q > 0 && norm_f > 0 ? dot / std::sqrt(norm_q * norm_f) : (norm_q == norm_f ? 1.0 : 0.0);
  }
};

struct LayerStats {
  bool conv = true;
  double max_abs = 0;
  bool negative = false;
  std::vector<double> hist;  // pass 2
  int zero_point = 0;
  std::vector<RangeCandidate> candidates;  // pass 3; the first is the percentile asked for
  Int8Panels panels;                        // pass 3: the folded weights in int8, at the first candidate's scale
  const RangeCandidate& best() const {
    const RangeCandidate* b = &candidates.front();
    for (const RangeCandidate& c : candidates)
      if (c.cosine() > b->cosine()) b = &c;
    return *b;
  }
};

enum class Pass { range, histogram, error };

class Calibrator : public LayerObserver {
 public:
  Pass pass = Pass::range;
  std::map<std::string, LayerStats> layers;

  void conv2d(const Conv2dLayer& l, int n, const float* src, const float* residual, const float* dst) override {
    if (l.shape.c_in == 1) return;  // the stem: stays as stored
    const int64_t count = int64_t(n) * l.shape.c_in * l.shape.h * l.shape.w;
    LayerStats& s = layers[l.name];
    if (pass != Pass::error) return observe_input(s, src, count);
    Conv2dShape shape = l.shape;
    shape.n = n;
    const GemmConvGeom g = conv2d_gemm_geom(shape);
    if (s.panels.empty()) s.panels = panels(l.name, l.shape.c_out, g.k(), l.weights, s, false);
    const int64_t out = int64_t(n) * l.out_floats();
    auto q = aligned_floats(size_t(out));
    auto scratch = aligned_floats(gemm_int8_scratch_floats(g) + 16);
    for (RangeCandidate& c : s.candidates) {
      const GemmInt8Args a{src, 1.f / c.scale, s.panels.input_zero_point, s.panels.packed.data(),
                           s.panels.w_sum.data(), c.dequant.data(), l.bias.empty() ? nullptr : l.bias.data(),
                           residual, q.get(), l.act};
      gemm_conv_int8(g, a, ThreadSplit{0, 1}, scratch.get());
      accumulate(c, q.get(), dst, out);
    }
  }

  void linear(const LinearLayer& l, int n, const float* src, const float* residual, const float* dst) override {
    LayerStats& s = layers[l.name];
    s.conv = false;
    if (pass != Pass::error) return observe_input(s, src, int64_t(n) * l.shape.in);
    if (s.panels.empty()) s.panels = panels(l.name, l.shape.out, l.shape.in, l.weights, s, true);
    const int64_t out = int64_t(n) * l.shape.out;
    auto q = aligned_floats(size_t(out));
    auto scratch = aligned_floats(linear_int8_scratch_floats(l.shape.in) + 16);
    for (RangeCandidate& c : s.candidates) {
      const LinearInt8Args a{src, 1.f / c.scale, s.panels.input_zero_point, s.panels.packed.data(),
                             s.panels.w_sum.data(), c.dequant.data(), l.bias.empty() ? nullptr : l.bias.data(),
                             residual, q.get(), l.act};
      linear_int8_panels(LinearShape{n, l.shape.in, l.shape.out}, a, ThreadSplit{0, 1}, scratch.get());
      accumulate(c, q.get(), dst, out);
    }
  }

 private:
  void observe_input(LayerStats& s, const float* x, int64_t count) {
    if (pass == Pass::range) {
      for (int64_t i = 0; i < count; ++i) {
        s.max_abs = std::max(s.max_abs, double(std::fabs(x[i])));
        s.negative = s.negative || x[i] < 0.f;
      }
      return;
    }
    if (s.hist.empty()) s.hist.assign(kBins, 0.0);
    const double per_bin = s.max_abs > 0 ? kBins / s.max_abs : 0;
    for (int64_t i = 0; i < count; ++i)
      s.hist[size_t(std::min<double>(kBins - 1, std::fabs(x[i]) * per_bin))] += 1;
  }

  // The panels at the first candidate's scale, and each candidate's dequant (the input scale
  // is a factor of it).
  static Int8Panels panels(const std::string& name, int rows, int64_t k, const std::vector<float>& folded,
                           LayerStats& s, bool linear) {
    Int8Stored q;
    q.values.resize(folded.size());
    q.scale.resize(size_t(rows));
    int8_quantize_rows(rows, k, folded.data(), q.values.data(), q.scale.data());
    q.input_scale = s.candidates.front().scale;
    q.input_zero_point = s.zero_point;
    Int8Panels p = int8_panels(name, rows, k, q, {}, linear);
    for (RangeCandidate& c : s.candidates) {
      c.dequant = p.dequant;
      for (float& d : c.dequant) d *= c.scale / q.input_scale;
    }
    return p;
  }

  static void accumulate(RangeCandidate& s, const float* q, const float* f, int64_t count) {
    for (int64_t i = 0; i < count; ++i) {
      s.dot += double(q[i]) * f[i];
      s.norm_q += double(q[i]) * q[i];
      s.norm_f += double(f[i]) * f[i];
    }
  }
};

float scale_of_range(const LayerStats& s, double range) {
  if (!(range > 0)) range = 1;  // an all-zero input: any scale
  return float(range / (s.negative ? 127.0 : 255.0));
}

// The range (a bin's upper edge) of least expected squared error over the histogram: values
// inside it cost the rounding's step^2 / 12, values beyond it their distance to it squared
// (bins taken at their centres). Suffix sums make it one pass over the bins.
double least_error_range(const LayerStats& s) {
  if (s.hist.empty() || !(s.max_abs > 0)) return s.max_abs;
  const double width = s.max_abs / kBins, levels = s.negative ? 127.0 : 255.0;
  std::vector<double> n(kBins + 1, 0.0), x(kBins + 1, 0.0), xx(kBins + 1, 0.0);  // counts, sums beyond bin b
  for (int b = kBins - 1; b >= 0; --b) {
    const double c = s.hist[size_t(b)], v = (b + 0.5) * width;
    n[size_t(b)] = n[size_t(b) + 1] + c;
    x[size_t(b)] = x[size_t(b) + 1] + c * v;
    xx[size_t(b)] = xx[size_t(b) + 1] + c * v * v;
  }
  double best = s.max_abs, best_error = -1;
  for (int b = 0; b < kBins; ++b) {
    const double range = (b + 1) * width, step = range / levels;
    const size_t beyond = size_t(b) + 1;
    const double clipped = xx[beyond] - 2 * range * x[beyond] + range * range * n[beyond];
    const double error = (n[0] - n[beyond]) * step * step / 12 + clipped;
    if (best_error < 0 || error < best_error) best_error = error, best = range;
  }
  return best;
}

// The scale from the histogram: the upper edge of the bin where the percentile falls.
float activation_scale(const LayerStats& s, double percentile) {
  double range = s.max_abs;
  if (percentile < 100 && !s.hist.empty()) {
    double total = 0;
    for (double c : s.hist) total += c;
    const double want = total * percentile / 100;
    double seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += s.hist[size_t(b)];
      if (seen >= want) {
        range = s.max_abs * (b + 1) / kBins;
        break;
      }
    }
  }
  return scale_of_range(s, range);
}

std::string percentile_label(double p) {
  if (p >= 100) return "max";
  char buf[32];
  std::snprintf(buf, sizeof buf, "p%g", p);
  return buf;
}

// Pass 3's candidates: the percentile asked for first, then (search_range) the others, each
// scale once.
std::vector<RangeCandidate> range_candidates(const LayerStats& s, const QuantizeOptions& o) {
  std::vector<RangeCandidate> out;
  const auto add = [&](const std::string& label, float scale) {
    for (const RangeCandidate& c : out)
      if (c.scale == scale) return;
    RangeCandidate c;
    c.label = label;
    c.scale = scale;
    out.push_back(std::move(c));
  };
  add(percentile_label(o.percentile), activation_scale(s, o.percentile));
  if (!o.search_range) return out;
  for (double p : {99.9, 99.999, 100.0}) add(percentile_label(p), activation_scale(s, p));
  add("mse", scale_of_range(s, least_error_range(s)));
  return out;
}

}  // namespace

std::vector<QuantizedLayer> quantize_weight_file(const std::string& in, const std::string& out, const float* phrases,
                                                 int n, const QuantizeOptions& options) {
  if (n < 1 || !phrases) throw Error(Status::bad_argument, "quantize: the calibration set has no phrases");
  if (!(options.percentile > 0 && options.percentile <= 100))
    throw Error(Status::bad_argument, "quantize: percentile " + std::to_string(options.percentile) + " is not within (0, 100]");
  auto file = WeightFile::open(in);
  if (file->has_int8())
    throw Error(Status::bad_file, in + ": already quantised (it has int8 tensors); quantise its fp32 source instead");
  LoadOptions lo;
  lo.mel = lo.melody = lo.rhythm = false;
  lo.storage.half = false;  // the folded fp32 weights in `weights` for pass 3
  const Model model(file, lo);
  const int64_t input_floats = int64_t(model.arch().input_frames) * model.arch().input_bands;
  for (int64_t i = 0; i < int64_t(n) * input_floats; ++i)
    if (!std::isfinite(phrases[i]))
      throw Error(Status::bad_argument, "quantize: calibration phrase " + std::to_string(i / input_floats) +
                                            ", element " + std::to_string(i % input_floats) + " is not finite (NaN or Inf)");
  Calibrator cal;
  RunOptions ro;
  ro.threads = 1;
  ro.observer = &cal;
  ro.mel = ro.melody = ro.rhythm = false;
  Workspace ws;
  Outputs outputs;
  const auto run_all = [&](Pass pass) {
    cal.pass = pass;
    for (int first = 0; first < n; first += options.batch) {
      const int b = std::min(options.batch, n - first);
      ws.reserve(model.workspace_bytes(b, 1));
      model.run(phrases + int64_t(first) * input_floats, b, outputs, ro, ws);
    }
  };
  run_all(Pass::range);
  run_all(Pass::histogram);
  for (auto& [name, s] : cal.layers) {
    s.candidates = range_candidates(s, options);
    s.zero_point = s.negative ? kInt8SignedZeroPoint : 0;
  }
  run_all(Pass::error);

  std::unique_ptr<std::regex> keep;
  try {
    if (!options.keep.empty()) keep = std::make_unique<std::regex>(options.keep);
  } catch (const std::regex_error& e) {
    throw Error(Status::bad_argument, "quantize: --keep '" + options.keep + "' is not a regular expression: " + e.what());
  }
  std::vector<QuantizedLayer> report;
  std::map<std::string, const LayerStats*> chosen;  // by weight tensor name
  for (const auto& [name, s] : cal.layers) {
    QuantizedLayer r;
    const RangeCandidate& best = s.best();
    r.name = name;
    r.input_scale = best.scale;
    r.input_zero_point = s.zero_point;
    r.range = best.label;
    r.cosine = best.cosine();
    r.int8 = r.cosine >= options.min_cosine && !(keep && std::regex_search(name, *keep));
    if (r.cosine < options.min_cosine) r.why = "cosine " + std::to_string(r.cosine) + " < " + std::to_string(options.min_cosine);
    else if (!r.int8) r.why = "--keep";
    if (r.int8) chosen[name + ".weight"] = &s;
    report.push_back(r);
  }
  for (const TensorInfo& t : file->tensors()) {  // the layers no observer saw: the stem
    const std::string suffix = ".weight";
    if (t.shape.size() != 4 || t.name.rfind("encoder.", 0) != 0) continue;
    const std::string layer = t.name.substr(0, t.name.size() - suffix.size());
    if (!cal.layers.count(layer)) report.push_back({layer, false, "one input channel (the stem)", 0, 0, 0, ""});
  }

  WeightWriter w(file->config());
  for (const MetaEntry& e : file->extra_metadata()) w.add_metadata(e);
  for (const TensorInfo& t : file->tensors()) {
    const std::vector<float> v = file->read_f32(t.name);
    const auto it = chosen.find(t.name);
    if (it == chosen.end()) {
      w.add(t.name, t.shape, v.data(), t.dtype);
      continue;
    }
    const int rows = int(t.shape[0]);
    const int64_t k = t.numel() / rows;
    std::vector<int8_t> w8(v.size());
    std::vector<float> scale(static_cast<size_t>(rows));
    int8_quantize_rows(rows, k, v.data(), w8.data(), scale.data());
    w.add_int8(t.name, t.shape, w8.data(), scale, it->second->best().scale, it->second->zero_point);
  }
  w.write(out);
  return report;
}

}  // namespace m2d
