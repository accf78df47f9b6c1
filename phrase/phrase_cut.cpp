// Phrase cutting; see phrase_cut.h.
#include "phrase/phrase_cut.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw Error(Status::bad_argument, "phrases: " + what);
}

// The beat nearest to t, or -1 when it is more than `snap` local beat periods away.
int snap_to_beat(const std::vector<double>& beats, double t, double snap) {
  const int n = static_cast<int>(beats.size());
  if (n == 0) return -1;
  const int hi = static_cast<int>(std::lower_bound(beats.begin(), beats.end(), t) - beats.begin());
  int best = -1;
  double bd = 1e300;
  for (int b : {hi - 1, hi}) {
    if (b < 0 || b >= n) continue;
    const double d = std::abs(beats[b] - t);
    if (d < bd) { bd = d; best = b; }
  }
  const double period = n > 1 ? beats[std::min(best + 1, n - 1)] - beats[std::max(best - 1, 0)] : 0;
  const double local = n > 1 ? period / (std::min(best + 1, n - 1) - std::max(best - 1, 0)) : 1e300;
  return bd <= snap * local ? best : -1;
}

}  // namespace

void validate(const PhraseConfig& c) {
  require(c.min_beats >= 1, "min_beats = " + std::to_string(c.min_beats) + " must be >= 1");
  // Below 2*min - 1 some song lengths cannot be cut into phrases of [min, max] beats.
  require(c.max_beats >= 2 * c.min_beats - 1, "max_beats = " + std::to_string(c.max_beats) +
                                                  " must be >= 2*min_beats - 1 = " + std::to_string(2 * c.min_beats - 1));
  require(c.cap_beat >= c.min_beats && c.cap_beat <= c.max_beats,
          "cap_beat = " + std::to_string(c.cap_beat) + " must be within [min_beats, max_beats]");
  require(c.snap_beats > 0, "snap_beats must be > 0");
  require(c.beats_per_bar >= 0, "beats_per_bar = " + std::to_string(c.beats_per_bar) + " must be >= 0 (0 or 1: no bars)");
  require(c.bar_phase >= 0, "bar_phase = " + std::to_string(c.bar_phase) + " must be >= 0");
}

const char* phrase_end_name(PhraseEnd e) {
  switch (e) {
    case PhraseEnd::boundary: return "boundary";
    case PhraseEnd::rest: return "rest";
    case PhraseEnd::long_tone: return "long_tone";
    case PhraseEnd::cap: return "cap";
    case PhraseEnd::song_end: return "end";
  }
  return "end";
}

std::vector<Phrase> cut_phrases(const PhraseInput& in, const PhraseConfig& cfg) {
  validate(cfg);
  const int n = static_cast<int>(in.beat_times.size());
  for (int i = 1; i < n; ++i)
    require(in.beat_times[i] > in.beat_times[i - 1], "beat " + std::to_string(i) + " at " +
                                                         std::to_string(in.beat_times[i]) + " s is not after the previous one");
  require(n == 0 || in.beat_times[0] >= 0, "the first beat is before 0 s");
  require(n == 0 || in.duration >= in.beat_times[n - 1], "duration " + std::to_string(in.duration) +
                                                             " s is before the last beat");
  require(in.duration >= 0, "duration is negative");
  if (cfg.cap_rule == CapRule::strongest_onset)
    require(static_cast<int>(in.beat_onset.size()) == n,
            "beat_onset has " + std::to_string(in.beat_onset.size()) + " values for " + std::to_string(n) + " beats");

  // Bar lines: every beats_per_bar-th beat from bar_phase. Phrases start on them where they can,
  // so events are moved to the nearest bar line (within half a bar).
  const int bpb = cfg.beats_per_bar;
  auto on_bar = [&](int b) { return bpb <= 1 || ((b - cfg.bar_phase) % bpb + bpb) % bpb == 0; };

  // Why a beat may end a phrase (the phrase then ends where that beat starts); first reason wins.
  std::vector<int> reason(n + 1, -1);
  auto mark = [&](double t, PhraseEnd why) {
    int b = snap_to_beat(in.beat_times, t, cfg.snap_beats);
    if (b < 0) return;
    if (bpb > 1) {
      int best = -1;
      for (int d = 0; d <= bpb / 2 && best < 0; ++d)
        for (int c : {b + d, b - d})  // ties go to the later bar line
          if (best < 0 && c >= 0 && c <= n && on_bar(c)) best = c;
      if (best < 0) return;
      b = best;
    }
    if (reason[b] < 0 || reason[b] > static_cast<int>(why)) reason[b] = static_cast<int>(why);
  };
  for (double t : in.boundaries) mark(t, PhraseEnd::boundary);
  for (const TimeSpan& r : in.rests) mark(r.start, PhraseEnd::rest);
  for (const TimeSpan& l : in.long_tones) mark(l.end, PhraseEnd::long_tone);

  // A valid end leaves either nothing or a phrase of at least min_beats behind it.
  auto valid = [&](int b) { return b == n || (b < n && n - b >= cfg.min_beats); };
  // The end of the phrase starting at b0, searching only bar lines when bars_only; -1 if none.
  auto pick = [&](int b0, bool bars_only, PhraseEnd* why) {
    const int hi = std::min(n, b0 + cfg.max_beats);
    for (int b = b0 + cfg.min_beats; b <= hi; ++b)
      if (b < n && valid(b) && reason[b] >= 0 && (!bars_only || on_bar(b))) {
        *why = static_cast<PhraseEnd>(reason[b]);
        return b;
      }
    if (n - b0 <= cfg.max_beats) {  // everything left fits in one phrase
      *why = PhraseEnd::song_end;
      return n;
    }
    *why = PhraseEnd::cap;
    int end = -1;
    if (cfg.cap_rule == CapRule::cap_beat) {
      // The nearest usable candidate to the cap beat (which may strand a short tail itself).
      for (int d = 0; end < 0 && d <= cfg.max_beats; ++d)
        for (int b : {b0 + cfg.cap_beat + d, b0 + cfg.cap_beat - d})
          if (end < 0 && b >= b0 + cfg.min_beats && b <= hi && valid(b) && (!bars_only || on_bar(b))) end = b;
    } else {
      float best = -1e30f;
      for (int b = b0 + cfg.min_beats; b <= hi; ++b)
        if (b < n && valid(b) && (!bars_only || on_bar(b)) && in.beat_onset[b] > best) { best = in.beat_onset[b]; end = b; }
    }
    return end;
  };

  std::vector<Phrase> out;
  int b0 = 0;
  while (true) {
    Phrase p;
    p.first_beat = b0;
    int end = bpb > 1 ? pick(b0, true, &p.why) : -1;
    if (end < 0) end = pick(b0, false, &p.why);
    if (end < 0) {  // unreachable: n - b0 > max_beats >= 2*min_beats - 1 leaves a valid beat
      end = b0 + cfg.min_beats;
      p.why = PhraseEnd::cap;
    }
    p.end_beat = end;
    p.start = out.empty() ? 0.0 : in.beat_times[b0];
    p.end = p.end_beat >= n ? in.duration : in.beat_times[p.end_beat];
    out.push_back(p);
    if (p.end_beat >= n) break;
    b0 = p.end_beat;
  }
  return out;
}

}  // namespace m2d
