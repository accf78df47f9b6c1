// Post-training int8 quantisation of a weight file (m2d-convert quantize; docs/precision.md):
// per-layer activation scales from calibration phrases, symmetric per-output-channel s8 weights,
// and the per-layer choice of int8 or the stored precision, by measurement.
#pragma once

#include <string>
#include <vector>

namespace m2d {

struct QuantizeOptions {
  // The activation scale of a layer: this percentile of |x| over every element of the layer's
  // input on the calibration phrases, / 255 (inputs >= 0) or / 127 (signed); 100 = the maximum.
  double percentile = 99.99;
  // search_range: pass 3 also measures each layer at the ranges of percentiles 99.9, 99.999 and
  // 100 and at the range that minimises the histogram's expected squared quantisation error,
  // and keeps the one whose int8 output is closest (cosine) to fp32; false: `percentile` only.
  bool search_range = true;
  // A layer is stored int8 when its int8 output (fp32 input, int8 weights and input) has at least
  // this cosine with its fp32 output over the calibration phrases; else it keeps its dtype.
  double min_cosine = 0.999;
  int batch = 8;  // phrases per calibration run
  // Layers whose name (e.g. "predictor.blocks.0.fc1") matches this ECMAScript regex keep their
  // dtype whatever their cosine; empty: none.
  std::string keep;
};

struct QuantizedLayer {
  std::string name;          // the layer's tensor prefix, e.g. "encoder.stages.2.1.conv2"
  bool int8 = false;         // stored int8 in the output file
  std::string why;           // when not: "one input channel", "cosine 0.9981 < 0.999", "--keep"
  double cosine = 0;         // the layer's int8 output against fp32 (0 where not measured)
  float input_scale = 0;
  int input_zero_point = 0;  // 0 or 128
  std::string range;         // where input_scale came from: "p99.99", "max", "mse", ...
};

// Reads `in`, calibrates on `phrases` ([n][input_frames * input_bands] fp32, the encoder's input),
// writes `out` atomically. Throws Error(bad_argument) for an empty calibration set, Error(bad_file)
// for a file that is already quantised.
std::vector<QuantizedLayer> quantize_weight_file(const std::string& in, const std::string& out, const float* phrases,
                                                 int n, const QuantizeOptions& options);

}  // namespace m2d
