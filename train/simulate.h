// A synthetic semi-supervised benchmark for co-ascent (m2d-coascent --simulate SEED): K classes
// in styles, phrase labels along songs following a sparse Markov chain, embeddings = class
// prototype + Gaussian noise, a few songs labelled. Both arms run the same training code with
// the same hyper-parameters; accuracy is argmax P on the unlabelled phrases' true labels.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "train/coascent.h"

namespace m2d {
namespace train {

struct SimulationConfig {
  int classes = 32;            // K
  int styles = 4;              // classes are split evenly among styles
  int successors = 3;          // non-zero entries per row of the true chain (sparse)
  double in_style = 0.85;      // probability mass of successors within the same style
  int dim = 64;                // embedding width (the small predictor's embed_dim)
  int songs = 200;
  int phrases_per_song = 16;
  double labelled_fraction = 0.05;  // of the songs (so labelled phrases keep their order)
  double noise = 1.5;          // embedding noise std, prototypes have unit-variance entries
  double style_spread = 1.0;   // style centre scale; class offsets around it have scale 1
  int hidden = 128, se = 8, blocks = 3;  // predictor
  CoascentConfig coascent;     // rounds, tau, alpha, epochs, batch, optimizer, threads
  SimulationConfig();
};

struct SimulationResult {
  double supervised_acc = 0;   // P trained on D_l only
  double coascent_acc = 0;     // P* of co-ascent
  double coascent_rescaled_acc = 0;  // argmax of P* rescaled with M* (information only)
  int rounds = 0;
  int64_t labelled = 0, unlabelled = 0;
  std::string stop_reason;
  std::string to_json() const;
};

// `on_round` (may be empty) sees the co-ascent arm's rounds.
SimulationResult simulate(uint64_t seed, const SimulationConfig& config,
                          const std::function<void(const RoundReport&)>& on_round = {});

}  // namespace train
}  // namespace m2d
