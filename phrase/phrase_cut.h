// Music phrases (SPEC §4): cut a song into runs of beats. A phrase starts where the previous one
// ended, takes at least `min_beats` beats, and ends at the first beat that is a fragment boundary,
// starts a rest, or ends a long tone; with none of those by `max_beats` it is capped (on beat
// `cap_beat` of the phrase, or on the strongest-onset candidate). Musical phrases start on
// downbeats, so by default events are moved to the nearest bar line (every `beats_per_bar`
// beats) and ends are searched on bar lines first, on any beat only when no bar line is usable
// (docs/phrases.md). A tail shorter than
// `min_beats` belongs to the previous phrase: the cutter looks ahead so that it never leaves one,
// which keeps every phrase within [min_beats, max_beats] whenever the song has that many beats.
// Pure logic on times and per-beat numbers; no audio, no global state, deterministic.
#pragma once

#include <string>
#include <vector>

#include "audio/melody.h"  // TimeSpan

namespace m2d {

enum class CapRule { cap_beat, strongest_onset };

struct PhraseConfig {
  int min_beats = 6;          // >= 1
  int max_beats = 16;         // >= 2*min_beats - 1 (else some song lengths have no valid cut)
  int cap_beat = 8;           // capped phrase length with CapRule::cap_beat, in [min_beats, max_beats]
  CapRule cap_rule = CapRule::cap_beat;  // strongest_onset: the candidate in [min, max] whose beat has the largest onset
  double snap_beats = 0.5;    // an event (boundary, rest start, tone end) marks the nearest beat if within this many beat periods, > 0
  int beats_per_bar = 4;      // bar lines every this many beats; events move to the nearest one and phrases end
                              // on them where the lengths allow (0 or 1: no bars, any beat may end a phrase)
  int bar_phase = 0;          // beat index of a bar line: 0 = the first tracked beat is a downbeat (no downbeat tracker)
};

// Throws Error(bad_argument) naming the field.
void validate(const PhraseConfig& cfg);

struct PhraseInput {
  std::vector<double> beat_times;    // seconds, strictly increasing
  std::vector<float> beat_onset;     // onset strength at each beat (same size), for CapRule::strongest_onset; may be empty otherwise
  std::vector<double> boundaries;    // fragment start times, seconds (the song start may be among them)
  std::vector<TimeSpan> rests;       // melody rests
  std::vector<TimeSpan> long_tones;  // melody long tones
  double duration = 0;               // seconds, >= the last beat
};

enum class PhraseEnd { boundary, rest, long_tone, cap, song_end };
const char* phrase_end_name(PhraseEnd e);  // "boundary", "rest", "long_tone", "cap", "end"

struct Phrase {
  int first_beat = 0, end_beat = 0;  // beats [first_beat, end_beat) of PhraseInput::beat_times
  double start = 0, end = 0;         // seconds; the first phrase starts at 0, the last ends at duration
  PhraseEnd why = PhraseEnd::song_end;
};

// The phrases of a song, in order, tiling [0, duration] without gaps or overlaps. A song with no
// beats is one phrase. Throws Error(bad_argument) for unsorted beats, a size mismatch, or a
// duration before the last beat.
std::vector<Phrase> cut_phrases(const PhraseInput& in, const PhraseConfig& cfg);

}  // namespace m2d
