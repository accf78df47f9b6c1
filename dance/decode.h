// Sequence decoding (SPEC §5): from per-phrase probabilities p_t (K each) and a row-stochastic
// transition matrix M (K x K) to one dance phrase per music phrase, plus top-k alternatives.
// Pure functions; no state.
#pragma once

#include <string>
#include <vector>

namespace m2d {

enum class DecodeMethod { viterbi, greedy };

struct DecodeOptions {
  DecodeMethod method = DecodeMethod::viterbi;
  // Weight of log M in the score log p_t(j) + lambda * log M(i -> j); >= 0. 0 ignores M.
  float lambda = 1.f;
  int top_k = 5;                 // alternatives listed per phrase, >= 1 (capped at K)
  bool forbid_repeats = false;   // never the same dance phrase twice in a row (needs K >= 2)
  void validate() const;         // throws Error(bad_argument)
};

struct Alternative {
  int dance = 0;
  float probability = 0;  // the model's p_t(dance)
};

struct DecodedPhrase {
  int dance = 0;
  float probability = 0;                  // the model's p_t of the chosen dance
  std::vector<Alternative> alternatives;  // top-k by p_t, descending (the chosen one included if it ranks)
};

// `probs` is [T][K], each row a distribution; `transition` is K*K row-major (M(i -> j) at
// i*K + j) or empty for "no preference" (uniform). Probabilities of 0 are floored at 1e-30
// before the log so that a zero never makes every path impossible. Throws Error(bad_argument)
// on ragged rows, a transition of the wrong size, or forbid_repeats with K = 1 and T > 1.
std::vector<DecodedPhrase> decode_sequence(const std::vector<std::vector<float>>& probs,
                                           const std::vector<float>& transition, const DecodeOptions& options);

// The path score log p + lambda log M that decode_sequence maximises (for tests and reports).
double sequence_score(const std::vector<std::vector<float>>& probs, const std::vector<float>& transition,
                      float lambda, const std::vector<int>& path);

// Checks that M is K x K, finite, non-negative and row-stochastic (each row sums to 1 within
// 1e-3); `name` is used in the message. Throws Error(bad_file).
void validate_transition(const std::vector<float>& transition, int k, const std::string& name);

const char* decode_method_name(DecodeMethod m);
DecodeMethod parse_decode_method(const std::string& s);  // "viterbi" | "greedy"

}  // namespace m2d
