// The predictor's tensors in and out of a weight file: load predictor.* (parameters and BN
// running statistics) from a WeightFile into a PredictorNet, and write a new file that is the
// input file with predictor.* and `transition` replaced (every other tensor, E included, copied
// unchanged in its stored dtype, and the metadata kept).
#pragma once

#include <string>
#include <vector>

#include "nets/weight_file.h"
#include "train/predictor_net.h"

namespace m2d {
namespace train {

// Throws Error(bad_file) naming the file and tensor when one is absent or misshapen.
void load_predictor(const WeightFile& file, PredictorNet<float>& net);

// transition: [K, K] row-stochastic, or empty to keep the input's (if any).
void write_with_predictor(const WeightFile& file, const PredictorNet<float>& net, const std::vector<float>& transition,
                          const std::string& out_path);

}  // namespace train
}  // namespace m2d
