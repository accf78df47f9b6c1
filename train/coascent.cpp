#include "train/coascent.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace m2d {
namespace train {
namespace {

void normalise_rows(std::vector<float>& m, int k) {
  for (int i = 0; i < k; ++i) {
    float* row = m.data() + static_cast<size_t>(i) * k;
    double sum = 0;
    for (int j = 0; j < k; ++j) sum += row[j];
    if (sum <= 0) {
      std::fill(row, row + k, 1.0f / k);
      continue;
    }
    const float inv = static_cast<float>(1.0 / sum);
    for (int j = 0; j < k; ++j) row[j] *= inv;
  }
}

double evaluate(PredictorNet<float>& net, const std::vector<float>& u, const std::vector<int32_t>& labels) {
  if (labels.empty()) return -1;
  const std::vector<float> probs = predict_probs(net, u.data(), static_cast<int64_t>(labels.size()));
  return accuracy(probs, net.shape().classes, labels);
}

}  // namespace

void CoascentConfig::validate() const {
  if (rounds < 0) throw Error(Status::bad_argument, "coascent: rounds = " + std::to_string(rounds) + " must be >= 0");
  if (!(tau >= 0 && tau < 1)) throw Error(Status::bad_argument, "coascent: tau = " + std::to_string(tau) + " must be in [0, 1)");
  if (!(alpha >= 0 && alpha <= 1))
    throw Error(Status::bad_argument, "coascent: alpha = " + std::to_string(alpha) + " must be in [0, 1]");
  train.validate();
}

std::vector<float> initial_transition(const PhraseSequences& labelled, const std::vector<int32_t>& class_style,
                                      int k) {
  if (static_cast<int>(class_style.size()) != k)
    throw Error(Status::bad_argument, "coascent: class_style has " + std::to_string(class_style.size()) +
                                          " entries, expected K = " + std::to_string(k));
  int styles = 0;
  for (int32_t s : class_style) styles = std::max(styles, s + 1);
  std::vector<double> counts(static_cast<size_t>(styles) * styles, 0.0);
  for (int64_t s = 0; s < labelled.songs(); ++s)
    for (int64_t t = labelled.song_begin[s] + 1; t < labelled.song_begin[s + 1]; ++t) {
      const int32_t a = labelled.labels[t - 1], b = labelled.labels[t];
      if (a < 0 || b < 0) continue;
      const int32_t sa = class_style[a], sb = class_style[b];
      if (sa >= 0 && sb >= 0) counts[static_cast<size_t>(sa) * styles + sb] += 1;
    }
  std::vector<float> m(static_cast<size_t>(k) * k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const int32_t si = class_style[i], sj = class_style[j];
      const double c = si >= 0 && sj >= 0 ? counts[static_cast<size_t>(si) * styles + sj] : 0.0;
      m[static_cast<size_t>(i) * k + j] = static_cast<float>(1.0 + c);
    }
  normalise_rows(m, k);
  return m;
}

std::vector<float> rescale_with_transition(const std::vector<float>& probs, const std::vector<int64_t>& song_begin,
                                           const std::vector<float>& transition, int k, int threads,
                                           bool filtered) {
  std::vector<float> out = probs;
  const int64_t songs = song_begin.empty() ? 0 : static_cast<int64_t>(song_begin.size()) - 1;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (threads > 1 && songs > 1)
  for (int64_t s = 0; s < songs; ++s) {
    std::vector<double> prior(k);
    for (int64_t t = song_begin[s] + 1; t < song_begin[s + 1]; ++t) {
      const float* prev = (filtered ? out.data() : probs.data()) + static_cast<size_t>(t - 1) * k;
      std::fill(prior.begin(), prior.end(), 0.0);
      for (int a = 0; a < k; ++a) {
        const double pa = prev[a];
        if (pa == 0) continue;
        const float* row = transition.data() + static_cast<size_t>(a) * k;
        for (int b = 0; b < k; ++b) prior[b] += pa * row[b];
      }
      float* cur = out.data() + static_cast<size_t>(t) * k;
      double sum = 0;
      for (int b = 0; b < k; ++b) sum += static_cast<double>(cur[b]) * prior[b];
      if (sum <= 0) continue;  // no evidence either way: keep the network's output
      for (int b = 0; b < k; ++b) cur[b] = static_cast<float>(cur[b] * prior[b] / sum);
    }
  }
  return out;
}

CoascentResult coascent(PredictorNet<float>& net, const CoascentData& data, const CoascentConfig& config,
                        const std::function<void(const RoundReport&)>& on_round) {
  config.validate();
  const int k = net.shape().classes, e = net.shape().embed;
  const PhraseSequences& dl = data.labelled;
  const PhraseSequences& du = data.unlabelled;
  if (dl.dim != e || (du.count() > 0 && du.dim != e))
    throw Error(Status::bad_argument, "coascent: embeddings have width " + std::to_string(dl.dim) +
                                          ", the predictor takes " + std::to_string(e));
  // Labelled phrases marked -1 (held out for validation) keep their place in the songs, so
  // they break adjacency for M_0, but are not trained on.
  std::vector<float> train_u;
  std::vector<int32_t> train_y;
  for (int64_t i = 0; i < dl.count(); ++i) {
    const int32_t y = dl.labels[i];
    if (y >= k)
      throw Error(Status::bad_argument, "coascent: labelled phrase with class " + std::to_string(y) +
                                            " outside [0, " + std::to_string(k) + ")");
    if (y < 0) continue;
    train_u.insert(train_u.end(), dl.u.begin() + i * e, dl.u.begin() + (i + 1) * e);
    train_y.push_back(y);
  }
  if (train_y.size() < 2) throw Error(Status::bad_argument, "coascent: need at least 2 labelled phrases to train on");

  CoascentResult result;
  Trainer trainer(net, config.train);
  if (config.init_train) trainer.fit(train_u.data(), train_y.data(), static_cast<int64_t>(train_y.size()));
  result.init_val_accuracy = evaluate(net, data.val_u, data.val_labels);
  std::vector<float> m = initial_transition(dl, data.class_style, k);

  const int64_t nu = du.count();
  int64_t prev_kept = -1;
  result.stop_reason = "max rounds";
  std::vector<float> mix_u;
  std::vector<int32_t> mix_y;
  for (int round = 0; round < config.rounds; ++round) {
    if (nu == 0) {
      result.stop_reason = "no unlabelled phrases";
      break;
    }
    const std::vector<float> raw = predict_probs(net, du.u.data(), nu);
    const std::vector<float> p = rescale_with_transition(raw, du.song_begin, m, k, config.train.threads, config.filtered);
    std::vector<int32_t> top(nu);
    std::vector<float> conf(nu);
    double conf_sum = 0;
    mix_u = train_u;
    mix_y = train_y;
    int64_t kept = 0;
    for (int64_t i = 0; i < nu; ++i) {
      const float* pi = p.data() + static_cast<size_t>(i) * k;
      top[i] = static_cast<int32_t>(std::max_element(pi, pi + k) - pi);
      conf[i] = pi[top[i]];
      conf_sum += conf[i];
      if (conf[i] > config.tau) {
        mix_u.insert(mix_u.end(), du.u.begin() + i * e, du.u.begin() + (i + 1) * e);
        mix_y.push_back(top[i]);
        ++kept;
      }
    }
    RoundReport rep;
    rep.round = round;
    rep.kept = kept;
    rep.total = nu;
    rep.mean_confidence = conf_sum / nu;
    if (kept <= prev_kept) {
      // Nothing new to learn from: P_k and M_k are the result.
      result.stop_reason = "kept set stopped growing";
      rep.val_accuracy = evaluate(net, data.val_u, data.val_labels);
      result.rounds.push_back(rep);
      if (on_round) on_round(rep);
      break;
    }
    prev_kept = kept;
    trainer.reset_optimizer();
    rep.train_loss = trainer.fit(mix_u.data(), mix_y.data(), static_cast<int64_t>(mix_y.size()));
    // M_{k+1} = M_k + Σ p_{t-1}(a) p_t(b) over consecutive phrases with top-1 labels a, b; then
    // momentum with M_k and row normalisation.
    std::vector<float> next = m;
    for (int64_t s = 0; s < du.songs(); ++s)
      for (int64_t t = du.song_begin[s] + 1; t < du.song_begin[s + 1]; ++t)
        next[static_cast<size_t>(top[t - 1]) * k + top[t]] += conf[t - 1] * conf[t];
    for (size_t i = 0; i < m.size(); ++i)
      m[i] = static_cast<float>(config.alpha * m[i] + (1 - config.alpha) * next[i]);
    normalise_rows(m, k);
    rep.val_accuracy = evaluate(net, data.val_u, data.val_labels);
    result.rounds.push_back(rep);
    if (on_round) on_round(rep);
    if (kept == nu) {
      result.stop_reason = "all kept";
      break;
    }
  }
  result.transition = std::move(m);
  return result;
}

}  // namespace train
}  // namespace m2d
