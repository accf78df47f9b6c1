// Co-ascent semi-supervised learning of the predictor (SPEC §6, the seed's Algorithm 1), on
// phrase embeddings u (E is fixed and never runs here). Decisions the spec leaves open are in
// docs/training.md ("The algorithm as implemented").
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "train/predictor_net.h"
#include "train/trainer.h"

namespace m2d {
namespace train {

// Phrases grouped by song, each song's phrases consecutive and in order.
struct PhraseSequences {
  int dim = 0;
  std::vector<float> u;              // [count, dim]
  std::vector<int32_t> labels;       // [count] class index, or -1 when unknown
  std::vector<int64_t> song_begin;   // song s is rows [song_begin[s], song_begin[s+1]); back() = count
  int64_t count() const { return dim ? static_cast<int64_t>(u.size()) / dim : 0; }
  int64_t songs() const { return song_begin.empty() ? 0 : static_cast<int64_t>(song_begin.size()) - 1; }
};

struct CoascentData {
  PhraseSequences labelled;          // D_l (labels all set)
  PhraseSequences unlabelled;        // D_u (labels ignored; the simulation keeps the truth elsewhere)
  std::vector<int32_t> class_style;  // [K] style index per class, -1 when unknown (M_0 counts by style)
  std::vector<float> val_u;          // held-out labelled phrases [n, dim] (may be empty)
  std::vector<int32_t> val_labels;
};

struct CoascentConfig {
  int rounds = 10;           // maximum rounds after the initial supervised training
  double tau = 0.9;          // keep a pseudo-label when its rescaled probability is > tau
  double alpha = 0.5;        // M momentum: M_{k+1} <- alpha M_k + (1-alpha) M_{k+1}
  bool init_train = true;    // train P on D_l before round 0 (Algorithm 1's Init)
  // Rescale with the previous phrase's rescaled probabilities (forward filtering along the
  // song, the default) or with the network's raw output for it (false).
  bool filtered = true;
  TrainConfig train;         // epochs per (re)training, batch, optimizer, seed, threads
  void validate() const;
};

struct RoundReport {
  int round = 0;
  int64_t kept = 0, total = 0;     // pseudo-labelled samples kept of D_u
  double mean_confidence = 0;      // mean max rescaled probability over D_u
  double val_accuracy = -1;        // on val (after this round's fine-tuning); -1 without val
  double train_loss = 0;           // last epoch's mean loss of this round's fine-tuning
};

struct CoascentResult {
  std::vector<float> transition;   // M* [K, K], row-stochastic
  std::vector<RoundReport> rounds;
  std::string stop_reason;         // "all kept", "kept set stopped growing", "max rounds"
  double init_val_accuracy = -1;
};

// M_0 (SPEC §6): every consecutive labelled pair of styles (a, b) adds 1 to every (i, j) with
// style(i) = a, style(j) = b; add-one smoothing; rows normalised. Classes of unknown style only
// get the smoothing.
std::vector<float> initial_transition(const PhraseSequences& labelled, const std::vector<int32_t>& class_style,
                                      int k);

// The rescaling of SPEC §6 along each song: p_t <- p_t ⊙ (p_{t-1} M), renormalised, where p_{t-1}
// is the network's own output for the previous phrase, or with `filtered` its rescaled value
// (the forward recursion of an HMM); the first phrase of a song is left as it is.
// probs [count, K] in, rescaled out.
std::vector<float> rescale_with_transition(const std::vector<float>& probs, const std::vector<int64_t>& song_begin,
                                           const std::vector<float>& transition, int k, int threads,
                                           bool filtered = false);

// The whole algorithm. `net` is trained in place (its initial weights are the starting point:
// random or a file's). `on_round` (may be empty) is called after every round.
CoascentResult coascent(PredictorNet<float>& net, const CoascentData& data, const CoascentConfig& config,
                        const std::function<void(const RoundReport&)>& on_round = {});

}  // namespace train
}  // namespace m2d
