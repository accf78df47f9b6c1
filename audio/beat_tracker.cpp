// m2d's beat tracker; see beat_tracker.h and docs/beats.md.
#include "audio/beat_tracker.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "common/error.h"

namespace m2d {
namespace {

void check(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "beats (m2d): " + what);
}

// Autocorrelation of the mean-removed envelope at integer lags [0, max_lag].
std::vector<double> autocorrelation(const std::vector<double>& o, int max_lag) {
  const int n = static_cast<int>(o.size());
  double mean = 0;
  for (double v : o) mean += v;
  mean /= std::max(1, n);
  std::vector<double> x(o.size());
  for (int i = 0; i < n; ++i) x[i] = o[i] - mean;
  std::vector<double> ac(max_lag + 1, 0.0);
  for (int lag = 0; lag <= max_lag && lag < n; ++lag) {
    double s = 0;
    for (int i = lag; i < n; ++i) s += x[i] * x[i - lag];
    ac[lag] = s / (n - lag);
  }
  return ac;
}

// The envelope's value at a beat: its max within +-1 frame.
double strength_at(const std::vector<double>& o, int64_t f) {
  double s = 0;
  for (int64_t k = f - 1; k <= f + 1; ++k)
    if (k >= 0 && k < static_cast<int64_t>(o.size())) s = std::max(s, o[static_cast<size_t>(k)]);
  return s;
}

// Weakest / strongest mean strength over the classes of beat index mod m (1 for m beats all alike).
double class_ratio(const std::vector<double>& strength, int m) {
  if (static_cast<int>(strength.size()) < 2 * m) return 1.0;
  std::vector<double> sum(m, 0.0);
  std::vector<int> cnt(m, 0);
  for (size_t i = 0; i < strength.size(); ++i) {
    sum[i % m] += strength[i];
    ++cnt[i % m];
  }
  double lo = 1e300, hi = 0;
  for (int k = 0; k < m; ++k) {
    const double v = sum[k] / cnt[k];
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  return hi > 0 ? lo / hi : 1.0;
}

// A faster level keeps at least this share of the slower one's salience.
constexpr double kMinSalienceKept = 0.7;
// Floor of the comb in the candidate score (a negative one would flip it).
constexpr double kMinPeriodicity = 1e-3;
// A first or last beat whose interval is this far from the median interval is off the grid.
constexpr double kEndSlack = 0.15;
// Multiples of a candidate's lag in its comb.
constexpr int kCombTeeth = 4;
// Tie-break tempo prior: log-normal, centred here, this many octaves wide (a factor 2 costs 20 %).
constexpr double kPriorBpm = 115, kPriorOctaves = 1.5;
// Extending the beats to the ends of the activation: a grid position is a beat where the
// activation's peak within this share of a beat period reaches kExtendShare of the median
// strength at the tracked beats; the step is the median of the kExtendIntervals intervals nearest
// that end (a song that speeds up or slows down keeps its last tempo).
constexpr double kExtendShare = 0.5, kExtendWindow = 0.1;
constexpr int kExtendIntervals = 4;
// Weak beats (below the share) the grid may cross to reach a strong one.
constexpr int kExtendWeak = 2;
// A half-beat switch: intervals at least kSwitchDeviation away from the median (with at most
// kSwitchGap regular ones between, over at most kSwitchSpan) whose deviations sum to half a beat
// (within kSwitchHalf), the kSwitchContext intervals before and after it at one tempo (within
// kSwitchTempo): a beat grid shifted by half a beat, not a tempo change.
constexpr double kSwitchDeviation = 0.15, kSwitchHalf = 0.15, kSwitchTempo = 0.06;
constexpr int kSwitchGap = 2, kSwitchSpan = 6, kSwitchContext = 4;

struct Candidate {
  double bpm = 0;
  BeatResult beats;
  std::vector<double> strength;  // the envelope at each beat
  double salience = 0;           // mean strength at the beats / mean of the envelope
};

}  // namespace

void validate(const MusicalBeatConfig& c) {
  check(c.sample_rate > 0, "sample_rate = " + std::to_string(c.sample_rate) + " is not > 0");
  check(c.hop_length > 0, "hop_length = " + std::to_string(c.hop_length) + " is not > 0");
  check(c.n_fft >= 2, "n_fft = " + std::to_string(c.n_fft) + " is not >= 2");
  check(c.min_bpm > 0 && c.max_bpm > c.min_bpm, "tempo range [" + std::to_string(c.min_bpm) + ", " +
                                                    std::to_string(c.max_bpm) + "] BPM is empty or not positive");
  check(c.tightness > 0, "tightness = " + std::to_string(c.tightness) + " is not > 0");
  check(c.subdivision_ratio > 0 && c.subdivision_ratio <= 1,
        "subdivision_ratio = " + std::to_string(c.subdivision_ratio) + " is not within (0, 1]");
  check(c.bpm >= 0, "bpm = " + std::to_string(c.bpm) + " is not >= 0");
}

std::vector<float> align_librosa_onset(const std::vector<float>& onset, const MusicalBeatConfig& c) {
  const size_t shift = c.librosa_centered ? static_cast<size_t>(c.n_fft / (2 * c.hop_length)) : 0;
  std::vector<float> aligned(onset.size(), 0.f);
  for (size_t t = 0; t + shift < onset.size(); ++t) aligned[t] = onset[t + shift];
  return aligned;
}

namespace {

// How the tracker picks a metrical level among the candidates: over the onset envelope by the
// hand-set score and the faster-level rule; over the network's activation by a linear score of
// the candidate's features learned on the training set (tools/beat_net/train_tempo_choice.py).
enum class LevelChoice { rules, learned };

// Learned weights of the level choice, per feature of TempoCandidate (tempo_features order):
// log2(bpm / 115), its square, log(salience / the best candidate's), log(comb), the class ratios
// over 2 and over 3 beats, and whether the candidate has a x2 relative whose class ratio says its
// beats are even (0/1). The first two are not fitted: they are a log-normal tempo prior centred at
// 130 BPM, 0.5 octave wide (a fitted one followed the training set's tempi and doubled 100 BPM
// songs); the other five are fitted around it (train_tempo_choice.py --prior-bpm 130 --prior-octaves 0.5).
constexpr double kLevelWeights[] = {0.7075, -2.0000, 1.4701, 1.8683, 1.3929, 0.3795, -1.4307};

// Candidates within this share of each other's tempo are one metrical level (the 4 % the level
// choice was fitted with: train_tempo_choice.py counts a candidate that near the true tempo right).
constexpr double kSameLevel = 0.04;

}  // namespace

std::vector<double> tempo_features(const TempoCandidate& k) {
  const double oct = std::log2(k.bpm / kPriorBpm);
  return {oct, oct * oct, std::log(std::max(1e-6, k.salience_share)), std::log(std::max(kMinPeriodicity, k.comb)),
          k.ratio2, k.ratio3, k.even_double ? 1.0 : 0.0};
}

TempoLevelConfidence tempo_level_confidence(const std::vector<TempoCandidate>& candidates) {
  TempoLevelConfidence out;
  const auto chosen = std::find_if(candidates.begin(), candidates.end(), [](const TempoCandidate& k) { return k.chosen; });
  if (chosen == candidates.end()) return out;
  double top = -1e300;
  for (const TempoCandidate& k : candidates) top = std::max(top, k.score);
  double total = 0, same_level = 0, best_other = -1e300;
  for (const TempoCandidate& k : candidates) {
    const double w = std::exp(k.score - top);
    total += w;
    if (std::abs(k.bpm / chosen->bpm - 1) < kSameLevel) {
      same_level += w;
    } else if (k.score > best_other) {
      best_other = k.score;
      out.alternative_bpm = k.bpm;
    }
  }
  out.probability = total > 0 ? same_level / total : 0.0;
  return out;
}

namespace {

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The intervals between consecutive positions (beat frames or times).
template <class T>
std::vector<double> intervals(const std::vector<T>& p) {
  std::vector<double> gaps;
  for (size_t i = 1; i < p.size(); ++i) gaps.push_back(static_cast<double>(p[i] - p[i - 1]));
  return gaps;
}

// [first, last) of the positions without their off-grid ends: the first and last beats have
// evidence on one side only, and one whose interval is more than kEndSlack away from the median
// interval is dropped (at the end, then at the start), keeping at least min_keep.
template <class T>
std::pair<size_t, size_t> regular_span(const std::vector<T>& p, size_t min_keep) {
  size_t lo = 0, hi = p.size();
  if (p.size() < 2) return {lo, hi};
  const double median = median_of(intervals(p));
  const auto off_grid = [&](size_t i) {  // the interval ending at position i
    return std::abs(static_cast<double>(p[i] - p[i - 1]) / median - 1) > kEndSlack;
  };
  while (hi - lo > min_keep && off_grid(hi - 1)) --hi;
  while (hi - lo > min_keep && off_grid(lo + 1)) ++lo;
  return {lo, hi};
}

}  // namespace

std::vector<double> repair_half_beat_switches(const std::vector<double>& b) {
  const size_t nb = b.size();
  if (nb < 2 * kSwitchContext + 2) return b;
  const std::vector<double> d = intervals(b);
  std::vector<double> e(d.size());
  const double m = median_of(d);
  if (!(m > 0)) return b;
  for (size_t i = 0; i < d.size(); ++i) e[i] = d[i] / m - 1;
  const auto deviates = [&](size_t i) { return std::abs(e[i]) > kSwitchDeviation; };
  // The switches, as runs of intervals [first, last].
  std::vector<std::pair<size_t, size_t>> runs;
  for (size_t i = 0; i < e.size();) {
    if (!deviates(i)) {
      ++i;
      continue;
    }
    long last = -1;
    double sum = 0;
    for (size_t k = i; k < e.size() && k - i < static_cast<size_t>(kSwitchSpan); ++k) {
      sum += e[k];
      if (deviates(k) && std::abs(std::abs(sum) - 0.5) < kSwitchHalf) last = static_cast<long>(k);
      bool regular_tail = k >= i + kSwitchGap;
      for (size_t q = k >= static_cast<size_t>(kSwitchGap) ? k - kSwitchGap : 0; regular_tail && q <= k; ++q)
        regular_tail = !deviates(q);
      if (regular_tail) break;  // more than kSwitchGap regular intervals: the cluster ended
    }
    // The intervals around it at one tempo, each regular at that tempo, and the cluster half a beat
    // of that tempo (a section at another tempo deviates from the song's median all along).
    bool one_tempo = false;
    if (last >= 0 && i >= static_cast<size_t>(kSwitchContext) &&
        static_cast<size_t>(last) + kSwitchContext < d.size()) {
      const std::vector<double> before(d.begin() + static_cast<long>(i) - kSwitchContext, d.begin() + static_cast<long>(i));
      const std::vector<double> after(d.begin() + last + 1, d.begin() + last + 1 + kSwitchContext);
      std::vector<double> around = before;
      around.insert(around.end(), after.begin(), after.end());
      const double local = median_of(around);
      double shift = 0;
      for (size_t k = i; k <= static_cast<size_t>(last); ++k) shift += d[k] / local - 1;
      one_tempo = std::abs(median_of(after) / median_of(before) - 1) < kSwitchTempo &&
                  std::all_of(around.begin(), around.end(),
                              [&](double g) { return std::abs(g / local - 1) <= kSwitchDeviation; }) &&
                  std::abs(std::abs(shift) - 0.5) < kSwitchHalf;
    }
    if (one_tempo) {
      runs.emplace_back(i, static_cast<size_t>(last));
      i = static_cast<size_t>(last) + 1;
    } else {
      ++i;
    }
  }
  if (runs.empty()) return b;
  // Segments of beats between the switches alternate between two phases; the one that lasts longer
  // is kept and the other's span refilled on its grid.
  std::vector<std::pair<size_t, size_t>> segments;
  size_t start = 0;
  for (const auto& [first, last] : runs) {
    segments.emplace_back(start, first);
    start = last + 1;
  }
  segments.emplace_back(start, nb - 1);
  double duration[2] = {0, 0};
  for (size_t k = 0; k < segments.size(); ++k) duration[k % 2] += b[segments[k].second] - b[segments[k].first];
  const size_t kept = duration[0] >= duration[1] ? 0 : 1;
  std::vector<double> out;
  size_t last_kept = 0;
  for (size_t k = kept; k < segments.size(); k += 2) {
    const auto [s0, s1] = segments[k];
    if (out.empty() && s0 > 0) {  // the other phase first: the grid stepped back over its span
      std::vector<double> before;
      for (double t = b[s0] - m; t >= b[0] - 0.25 * m && t >= 0; t -= m) before.push_back(t);
      out.assign(before.rbegin(), before.rend());
    }
    if (!out.empty()) {  // between two kept segments (or the stepped-back start): evenly spaced
      const double left = out.back(), right = b[s0];
      const long steps = std::max(1L, std::lround((right - left) / m));
      for (long q = 1; q < steps; ++q) out.push_back(left + static_cast<double>(q) * (right - left) / static_cast<double>(steps));
    }
    out.insert(out.end(), b.begin() + static_cast<long>(s0), b.begin() + static_cast<long>(s1) + 1);
    last_kept = s1;
  }
  for (double t = b[last_kept] + m; last_kept + 1 < nb && t <= b.back() + 0.25 * m; t += m) out.push_back(t);
  return out;
}

namespace {

// The dynamic programme (librosa's beat_track) ends its beats early: its trim drops the last
// strong beat as librosa does, and its local score, smoothed over a period, fades within a period
// of either end. Over the beat network's activation, whose peaks are the beats and whose floor is
// near 0, the tracked grid is continued to both ends while one of its next kExtendWeak + 1
// positions holds a peak as strong as the song's beats (the weak positions before it are beats
// too: a bar's weak beats between two strong ones).
void extend_to_ends(const std::vector<double>& o, std::vector<int64_t>& frames) {
  const int64_t n = static_cast<int64_t>(o.size());
  if (frames.size() < 3) return;
  // From the grid, not from an end beat off it: continued from an irregular tail, the grid would
  // keep the tail.
  const auto [first, last] = regular_span(frames, 3);
  frames = std::vector<int64_t>(frames.begin() + static_cast<long>(first), frames.begin() + static_cast<long>(last));
  std::vector<double> strength;
  for (int64_t f : frames) strength.push_back(strength_at(o, f));
  const double threshold = kExtendShare * median_of(strength);
  if (!(threshold > 0)) return;
  // The step near one end: the median of the intervals nearest it, in frames.
  auto step_at = [&](bool at_end) {
    std::vector<double> gaps;
    const size_t m = std::min<size_t>(kExtendIntervals, frames.size() - 1);
    for (size_t i = 0; i < m; ++i) {
      const size_t a = at_end ? frames.size() - 2 - i : i;
      gaps.push_back(static_cast<double>(frames[a + 1] - frames[a]));
    }
    return median_of(gaps);
  };
  // The activation's peak near `at` (frame), or -1 when `at` lies outside the signal.
  auto peak_near = [&](double at, double step) -> int64_t {
    const int64_t centre = std::llround(at);
    if (centre < 0 || centre >= n) return -1;
    const int64_t w = std::max<int64_t>(1, std::llround(kExtendWindow * step));
    int64_t best = centre;
    for (int64_t k = std::max<int64_t>(0, centre - w); k <= std::min<int64_t>(n - 1, centre + w); ++k)
      if (o[static_cast<size_t>(k)] > o[static_cast<size_t>(best)]) best = k;
    return best;
  };
  auto strong = [&](int64_t f) { return f >= 0 && o[static_cast<size_t>(f)] >= threshold; };
  for (const bool at_end : {true, false}) {
    const double step = step_at(at_end);
    const double dir = at_end ? 1.0 : -1.0;
    std::vector<int64_t> added;
    int64_t edge = at_end ? frames.back() : frames.front();
    for (bool more = true; more;) {
      more = false;
      for (int k = 1; k <= kExtendWeak + 1 && !more; ++k) {
        const int64_t next = peak_near(edge + k * dir * step, step);
        if (!strong(next) || (next - edge) * dir <= 0) continue;  // a peak back at the edge ends it
        for (int j = 1; j < k; ++j)  // the weak beats between, evenly spaced
          added.push_back(edge + std::llround(static_cast<double>(j) * static_cast<double>(next - edge) / k));
        added.push_back(edge = next);
        more = true;
      }
    }
    if (at_end) {
      frames.insert(frames.end(), added.begin(), added.end());
    } else {
      frames.insert(frames.begin(), added.rbegin(), added.rend());
    }
  }
}

// The tracker over an envelope whose frame t is the music at t * hop (aligned), beats shifted by
// offset_seconds at the end.
BeatResult track_envelope(const std::vector<float>& aligned, const MusicalBeatConfig& c, double offset_seconds,
                          LevelChoice choice, std::vector<TempoCandidate>* report) {
  BeatResult out;
  const int n = static_cast<int>(aligned.size());
  std::vector<double> o(aligned.begin(), aligned.end());
  if (std::all_of(o.begin(), o.end(), [](double v) { return v == 0; })) return out;

  const double fps = static_cast<double>(c.sample_rate) / c.hop_length;
  const auto lag_of = [&](double bpm) { return 60.0 * fps / bpm; };
  BeatConfig bc;
  bc.tempo.sample_rate = c.sample_rate;
  bc.tempo.hop_length = c.hop_length;
  bc.tightness = c.tightness;
  bc.trim = true;

  double mean_o = 0;
  for (double v : o) mean_o += v;
  mean_o /= n;
  auto track = [&](double bpm) {
    Candidate k;
    k.bpm = bpm;
    bc.bpm = bpm;
    k.beats = beat_track(aligned, bc);
    for (int64_t f : k.beats.frames) k.strength.push_back(strength_at(o, f));
    double s = 0;
    for (double v : k.strength) s += v;
    k.salience = k.strength.empty() ? 0.0 : s / k.strength.size() / mean_o;
    return k;
  };

  Candidate best;
  if (c.bpm > 0) {
    best = track(c.bpm);
  } else {
    const int max_lag = static_cast<int>(std::ceil(lag_of(c.min_bpm / 4.0))) + 2;
    const std::vector<double> ac = autocorrelation(o, max_lag);
    // A lag refined to its local autocorrelation peak (+-4 %), then parabolically to a fraction.
    auto peak_near = [&](double lag) {
      const int lo = std::max(1, static_cast<int>(std::floor(lag * 0.96)));
      const int hi = std::min(max_lag - 1, static_cast<int>(std::ceil(lag * 1.04)));
      int b = std::clamp(static_cast<int>(std::lround(lag)), lo, hi);
      for (int l = lo; l <= hi; ++l)
        if (ac[l] > ac[b]) b = l;
      const double y0 = ac[b - 1], y1 = ac[b], y2 = ac[b + 1];
      const double den = y0 - 2 * y1 + y2;
      const double d = den < 0 ? std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5) : 0.0;
      return b + d;
    };
    const int lo = std::max(2, static_cast<int>(std::floor(lag_of(c.max_bpm))));
    const int hi = std::min(max_lag - 2, static_cast<int>(std::ceil(lag_of(c.min_bpm))));
    int top = lo;
    for (int l = lo; l <= hi; ++l)
      if (ac[l] > ac[top]) top = l;
    const double top_lag = peak_near(top);
    // Candidates: the strongest periodicity and its metrical relatives; the most salient one
    // (beats on the strongest onsets) is a metrical level of the song, often a slow one.
    std::vector<Candidate> cands;
    for (double r : {1.0 / 3, 0.5, 2.0 / 3, 0.75, 1.0, 4.0 / 3, 1.5, 2.0, 3.0}) {  // r multiplies the tempo
      const double want = top_lag / r;
      if (want < 2 || want >= max_lag - 1) continue;
      const double bpm = 60.0 * fps / peak_near(want);
      if (bpm < c.min_bpm || bpm > c.max_bpm) continue;
      bool seen = false;
      for (const Candidate& k : cands) seen = seen || std::abs(k.bpm / bpm - 1) < 0.03;
      if (!seen) cands.push_back(track(bpm));
    }
    if (cands.empty()) cands.push_back(track(60.0 * fps / top_lag));
    // Over the activation, also twice each candidate (a fast song whose strongest periodicity is
    // 2.5 beats long has its tempo among no relative of it).
    if (choice == LevelChoice::learned)
      for (size_t i = 0, n0 = cands.size(); i < n0; ++i) {
        const double want = 2 * cands[i].bpm;
        bool seen = want > c.max_bpm || lag_of(want) < 2;
        for (const Candidate& k : cands) seen = seen || std::abs(k.bpm / want - 1) < 0.03;
        if (!seen) cands.push_back(track(want));  // not refined: at short lags a frame is 4-7 % of the lag
      }
    const double ac_top = ac[top] > 0 ? ac[top] : 1.0;
    // Comb: the mean autocorrelation at 1, 2, 3 and 4 times a candidate's lag. A beat repeats at
    // the half bar and the bar; a 4:3 or 3:2 level (the dotted eighth of a 3-3-2 rhythm) repeats
    // at its own lag but not at its multiples.
    auto comb = [&](const Candidate& k) {
      double sum = 0;
      for (int m = 1; m <= kCombTeeth; ++m) {
        const long l = std::lround(m * lag_of(k.bpm));
        if (l < static_cast<long>(ac.size())) sum += std::max(0.0, ac[l] / ac_top);
      }
      return std::max(kMinPeriodicity, sum / kCombTeeth);
    };
    // The most salient candidate, weighted by its comb (a level whose beats land on strong onsets
    // but that does not repeat, e.g. 3 beats of a 4/4 song, loses) and, as a tie-break, by a wide
    // log-normal tempo prior.
    auto score = [&](const Candidate& k) {
      const double octaves = std::log2(k.bpm / kPriorBpm) / kPriorOctaves;
      return k.salience * comb(k) * std::exp(-0.5 * octaves * octaves);
    };
    int pick = 0;
    for (int i = 1; i < static_cast<int>(cands.size()); ++i)
      if (score(cands[i]) > score(cands[pick])) pick = i;
    // Then faster, to x2 or x3, while the beats between are as strong as the beats and sit on
    // onsets as well (a level between the onsets loses salience).
    for (bool faster = choice == LevelChoice::rules; faster;) {
      faster = false;
      for (int m : {2, 3})
        for (int i = 0; i < static_cast<int>(cands.size()) && !faster; ++i)
          if (std::abs(cands[i].bpm / (cands[pick].bpm * m) - 1) < 0.03 &&
              class_ratio(cands[i].strength, m) >= c.subdivision_ratio &&
              cands[i].salience >= kMinSalienceKept * cands[pick].salience) {
            pick = i;
            faster = true;
          }
    }
    std::vector<TempoCandidate> described;
    double top_salience = 0;
    for (const Candidate& k : cands) top_salience = std::max(top_salience, k.salience);
    for (const Candidate& k : cands) {
      TempoCandidate d;
      d.bpm = k.bpm;
      d.salience_share = top_salience > 0 ? k.salience / top_salience : 0.0;
      d.comb = comb(k);
      d.ratio2 = class_ratio(k.strength, 2);
      d.ratio3 = class_ratio(k.strength, 3);
      described.push_back(d);
    }
    for (TempoCandidate& d : described)
      for (const TempoCandidate& e : described)
        d.even_double = d.even_double || (std::abs(e.bpm / (2 * d.bpm) - 1) < 0.03 && e.ratio2 >= c.subdivision_ratio);
    if (choice == LevelChoice::learned) {
      double best_score = -1e300;
      for (size_t i = 0; i < described.size(); ++i) {
        const std::vector<double> f = tempo_features(described[i]);
        double sc = 0;
        for (size_t q = 0; q < f.size(); ++q) sc += kLevelWeights[q] * f[q];
        described[i].score = sc;
        if (sc > best_score) {
          best_score = sc;
          pick = static_cast<int>(i);
        }
      }
    } else {
      for (size_t i = 0; i < described.size(); ++i) described[i].score = score(cands[i]);
    }
    described[static_cast<size_t>(pick)].chosen = true;
    if (report) *report = std::move(described);
    best = std::move(cands[pick]);
  }
  if (choice == LevelChoice::learned) extend_to_ends(o, best.beats.frames);

  // Sub-frame refinement: the envelope's peak within +-1 frame, parabolic.
  for (int64_t f : best.beats.frames) {
    int64_t p = f;
    for (int64_t k = f - 1; k <= f + 1; ++k)
      if (k >= 1 && k + 1 < n && o[k] > o[p]) p = k;
    double t = static_cast<double>(p);
    if (p >= 1 && p + 1 < n) {
      const double y0 = o[p - 1], y1 = o[p], y2 = o[p + 1];
      const double den = y0 - 2 * y1 + y2;
      if (den < 0) t += std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5);
    }
    const double sec = std::max(0.0, t / fps + offset_seconds);
    if (!out.times.empty() && sec <= out.times.back()) continue;
    out.times.push_back(sec);
    out.frames.push_back(static_cast<int64_t>(std::lround(sec * fps)));
  }
  if (out.times.size() > 1) {
    out.bpm = 60.0 / median_of(intervals(out.times));
    // Off-grid first and last beats are dropped rather than danced on.
    const auto [first, last] = regular_span(out.times, 2);
    out.times = std::vector<double>(out.times.begin() + static_cast<long>(first), out.times.begin() + static_cast<long>(last));
    out.frames = std::vector<int64_t>(out.frames.begin() + static_cast<long>(first), out.frames.begin() + static_cast<long>(last));
  } else {
    out.bpm = best.bpm;
  }
  // Over the activation, a switch of the grid by half a beat within the song is the network's
  // doubt between the beat and its off-beat (a song keeps its beat phase), not the music's.
  if (choice == LevelChoice::learned && !out.times.empty()) {
    const std::vector<double> repaired = repair_half_beat_switches(out.times);
    if (repaired != out.times) {
      out.times.clear();
      out.frames.clear();
      for (double t : repaired)
        if (t < n / fps) {
          out.times.push_back(t);
          out.frames.push_back(static_cast<int64_t>(std::lround(t * fps)));
        }
      if (out.times.size() > 1) out.bpm = 60.0 / median_of(intervals(out.times));
    }
  }
  out.period = static_cast<int>(std::lround(lag_of(best.bpm)));
  return out;
}

}  // namespace

BeatResult track_beats_m2d(const std::vector<float>& onset, const MusicalBeatConfig& c) {
  validate(c);
  return track_envelope(align_librosa_onset(onset, c), c, c.offset_seconds, LevelChoice::rules, nullptr);
}

BeatResult track_beats_activation(const std::vector<float>& activation, const MusicalBeatConfig& c,
                                  std::vector<TempoCandidate>* candidates) {
  validate(c);
  return track_envelope(activation, c, c.activation_offset_seconds, LevelChoice::learned, candidates);
}

}  // namespace m2d
