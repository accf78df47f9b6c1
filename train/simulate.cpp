#include "train/simulate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "train/rng.h"

namespace m2d {
namespace train {

SimulationConfig::SimulationConfig() {
  coascent.train.epochs = 30;
  coascent.train.batch = 32;
  coascent.train.optimizer.lr = 1e-3;
  coascent.train.optimizer.weight_decay = 1e-4;
  coascent.rounds = 8;
}

std::string SimulationResult::to_json() const {
  nlohmann::json j;
  j["supervised_acc"] = supervised_acc;
  j["coascent_acc"] = coascent_acc;
  j["coascent_rescaled_acc"] = coascent_rescaled_acc;
  j["rounds"] = rounds;
  j["labelled"] = labelled;
  j["unlabelled"] = unlabelled;
  j["stop_reason"] = stop_reason;
  return j.dump();
}

SimulationResult simulate(uint64_t seed, const SimulationConfig& c,
                          const std::function<void(const RoundReport&)>& on_round) {
  if (c.classes < 2 || c.styles < 1 || c.styles > c.classes || c.successors < 1 || c.dim < 1 || c.songs < 2 ||
      c.phrases_per_song < 2 || !(c.labelled_fraction > 0 && c.labelled_fraction < 1))
    throw Error(Status::bad_argument, "simulate: configuration out of range");
  Rng rng(seed * 0x9E3779B97F4A7C15ull + 17);
  const int k = c.classes, d = c.dim;
  std::vector<int32_t> style(k);
  for (int i = 0; i < k; ++i) style[i] = i * c.styles / k;
  // Prototypes: a style centre plus a class offset.
  std::vector<double> centre(static_cast<size_t>(c.styles) * d), proto(static_cast<size_t>(k) * d);
  for (double& x : centre) x = c.style_spread * rng.normal();
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < d; ++j) proto[static_cast<size_t>(i) * d + j] = centre[static_cast<size_t>(style[i]) * d + j] + rng.normal();
  // Sparse chain: each class has `successors` next classes, mostly of its own style.
  std::vector<std::vector<std::pair<int, double>>> next(k);
  for (int i = 0; i < k; ++i) {
    std::vector<int> same, other;
    for (int j = 0; j < k; ++j) (style[j] == style[i] ? same : other).push_back(j);
    double total = 0;
    for (int s = 0; s < c.successors; ++s) {
      const bool in = other.empty() || rng.uniform() < c.in_style;
      std::vector<int>& pool = in ? same : other;
      const int j = pool[rng.below(pool.size())];
      const double w = 0.5 + rng.uniform();
      next[i].push_back({j, w});
      total += w;
    }
    for (auto& [j, w] : next[i]) w /= total;
  }
  // Songs.
  const int labelled_songs = std::max(1, static_cast<int>(std::lround(c.labelled_fraction * c.songs)));
  CoascentData data;
  data.class_style = style;
  std::vector<int32_t> truth;
  for (PhraseSequences* ps : {&data.labelled, &data.unlabelled}) {
    ps->dim = d;
    ps->song_begin = {0};
  }
  for (int s = 0; s < c.songs; ++s) {
    PhraseSequences& ps = s < labelled_songs ? data.labelled : data.unlabelled;
    int cls = static_cast<int>(rng.below(k));
    for (int t = 0; t < c.phrases_per_song; ++t) {
      if (t > 0) {
        double r = rng.uniform();
        int pick = next[cls].back().first;
        for (auto& [j, w] : next[cls]) {
          if (r < w) {
            pick = j;
            break;
          }
          r -= w;
        }
        cls = pick;
      }
      for (int j = 0; j < d; ++j)
        ps.u.push_back(static_cast<float>(proto[static_cast<size_t>(cls) * d + j] + c.noise * rng.normal()));
      if (&ps == &data.labelled) ps.labels.push_back(cls);
      else {
        ps.labels.push_back(-1);
        truth.push_back(cls);
      }
    }
    ps.song_begin.push_back(ps.count());
  }

  // The unlabelled phrases' truth as the validation set: co-ascent never trains on val, so the
  // per-round accuracy it reports is the benchmark's own measure, round by round.
  data.val_u = data.unlabelled.u;
  data.val_labels = truth;
  PredictorShape shape;
  shape.embed = d;
  shape.hidden = c.hidden;
  shape.se = c.se;
  shape.blocks = c.blocks;
  shape.classes = k;
  SimulationResult res;
  res.labelled = data.labelled.count();
  res.unlabelled = data.unlabelled.count();
  {
    // Supervised arm: Algorithm 1's Init alone.
    PredictorNet<float> net(shape);
    net.init(seed);
    CoascentConfig sup = c.coascent;
    sup.rounds = 0;
    coascent(net, data, sup);
    res.supervised_acc = accuracy(predict_probs(net, data.unlabelled.u.data(), res.unlabelled), k, truth);
  }
  PredictorNet<float> net(shape);
  net.init(seed);
  const CoascentResult r = coascent(net, data, c.coascent, on_round);
  const std::vector<float> probs = predict_probs(net, data.unlabelled.u.data(), res.unlabelled);
  res.coascent_acc = accuracy(probs, k, truth);
  res.coascent_rescaled_acc =
      accuracy(rescale_with_transition(probs, data.unlabelled.song_begin, r.transition, k, c.coascent.train.threads), k, truth);
  res.rounds = static_cast<int>(r.rounds.size());
  res.stop_reason = r.stop_reason;
  return res;
}

}  // namespace train
}  // namespace m2d
