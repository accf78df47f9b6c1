#include "dance/decode.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "common/error.h"

namespace m2d {
namespace {

constexpr double kProbFloor = 1e-30;
constexpr double kNegInf = -std::numeric_limits<double>::infinity();

double log_p(float p) { return std::log(std::max<double>(p, kProbFloor)); }

double log_m(const std::vector<float>& m, int k, int i, int j) {
  return m.empty() ? 0.0 : log_p(m[static_cast<size_t>(i) * k + j]);
}

std::vector<Alternative> top_alternatives(const std::vector<float>& p, int top_k) {
  std::vector<int> order(p.size());
  std::iota(order.begin(), order.end(), 0);
  const size_t n = std::min<size_t>(static_cast<size_t>(top_k), p.size());
  // Ties go to the lower index so that output is stable across platforms.
  std::partial_sort(order.begin(), order.begin() + n, order.end(),
                    [&](int a, int b) { return p[a] > p[b] || (p[a] == p[b] && a < b); });
  std::vector<Alternative> out;
  for (size_t i = 0; i < n; ++i) out.push_back({order[i], p[order[i]]});
  return out;
}

}  // namespace

void DecodeOptions::validate() const {
  if (!(lambda >= 0) || !std::isfinite(lambda))
    throw Error(Status::bad_argument, "decode: lambda = " + std::to_string(lambda) + " must be finite and >= 0");
  if (top_k < 1) throw Error(Status::bad_argument, "decode: top_k = " + std::to_string(top_k) + " must be >= 1");
}

void validate_transition(const std::vector<float>& m, int k, const std::string& name) {
  if (m.size() != static_cast<size_t>(k) * k)
    throw Error(Status::bad_file, name + ": transition matrix has " + std::to_string(m.size()) + " values, expected K x K = " +
                                      std::to_string(static_cast<long long>(k) * k));
  for (int i = 0; i < k; ++i) {
    double sum = 0;
    for (int j = 0; j < k; ++j) {
      const float v = m[static_cast<size_t>(i) * k + j];
      if (!std::isfinite(v) || v < 0)
        throw Error(Status::bad_file, name + ": transition M(" + std::to_string(i) + " -> " + std::to_string(j) + ") = " +
                                          std::to_string(v) + " is not a finite probability");
      sum += v;
    }
    if (std::fabs(sum - 1.0) > 1e-3)
      throw Error(Status::bad_file, name + ": transition row " + std::to_string(i) + " sums to " + std::to_string(sum) +
                                        ", expected 1 (M must be row-stochastic)");
  }
}

double sequence_score(const std::vector<std::vector<float>>& probs, const std::vector<float>& m, float lambda,
                      const std::vector<int>& path) {
  double s = 0;
  for (size_t t = 0; t < path.size(); ++t) {
    s += log_p(probs[t][path[t]]);
    if (t > 0) s += lambda * log_m(m, static_cast<int>(probs[t].size()), path[t - 1], path[t]);
  }
  return s;
}

std::vector<DecodedPhrase> decode_sequence(const std::vector<std::vector<float>>& probs, const std::vector<float>& m,
                                           const DecodeOptions& options) {
  options.validate();
  const int steps = static_cast<int>(probs.size());
  if (steps == 0) return {};
  const int k = static_cast<int>(probs[0].size());
  if (k == 0) throw Error(Status::bad_argument, "decode: K = 0 probabilities per phrase");
  for (int t = 0; t < steps; ++t)
    if (static_cast<int>(probs[t].size()) != k)
      throw Error(Status::bad_argument, "decode: phrase " + std::to_string(t) + " has " + std::to_string(probs[t].size()) +
                                            " probabilities, phrase 0 has " + std::to_string(k));
  if (!m.empty() && m.size() != static_cast<size_t>(k) * k)
    throw Error(Status::bad_argument, "decode: transition has " + std::to_string(m.size()) + " values, expected K x K = " +
                                          std::to_string(static_cast<long long>(k) * k));
  if (options.forbid_repeats && k < 2 && steps > 1)
    throw Error(Status::bad_argument, "decode: forbid_repeats needs at least 2 dance phrases, the model has K = 1");

  const double lambda = options.lambda;
  std::vector<int> path(steps);
  if (options.method == DecodeMethod::greedy) {
    // Left to right, each step the best continuation of the choice already made.
    for (int t = 0; t < steps; ++t) {
      double best = kNegInf;
      int arg = -1;
      for (int j = 0; j < k; ++j) {
        if (t > 0 && options.forbid_repeats && j == path[t - 1]) continue;
        const double s = log_p(probs[t][j]) + (t > 0 ? lambda * log_m(m, k, path[t - 1], j) : 0.0);
        if (arg < 0 || s > best) best = s, arg = j;
      }
      path[t] = arg;
    }
  } else {
    // Viterbi in log space; back-pointers [T][K].
    std::vector<double> score(k), next(k);
    std::vector<int> back(static_cast<size_t>(steps) * k, -1);
    for (int j = 0; j < k; ++j) score[j] = log_p(probs[0][j]);
    for (int t = 1; t < steps; ++t) {
      for (int j = 0; j < k; ++j) {
        double best = kNegInf;
        int arg = -1;
        for (int i = 0; i < k; ++i) {
          if (options.forbid_repeats && i == j) continue;
          const double s = score[i] + lambda * log_m(m, k, i, j);
          if (arg < 0 || s > best) best = s, arg = i;
        }
        next[j] = best + log_p(probs[t][j]);
        back[static_cast<size_t>(t) * k + j] = arg;
      }
      score.swap(next);
    }
    int arg = 0;
    for (int j = 1; j < k; ++j)
      if (score[j] > score[arg]) arg = j;
    for (int t = steps - 1; t >= 0; --t) {
      path[t] = arg;
      if (t > 0) arg = back[static_cast<size_t>(t) * k + arg];
    }
  }

  std::vector<DecodedPhrase> out(steps);
  for (int t = 0; t < steps; ++t) {
    out[t].dance = path[t];
    out[t].probability = probs[t][path[t]];
    out[t].alternatives = top_alternatives(probs[t], options.top_k);
  }
  return out;
}

const char* decode_method_name(DecodeMethod m) { return m == DecodeMethod::greedy ? "greedy" : "viterbi"; }

DecodeMethod parse_decode_method(const std::string& s) {
  if (s == "viterbi") return DecodeMethod::viterbi;
  if (s == "greedy") return DecodeMethod::greedy;
  throw Error(Status::bad_argument, "decode: method '" + s + "' is not one of viterbi, greedy");
}

}  // namespace m2d
