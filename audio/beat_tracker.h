// m2d's own beat tracker (docs/beats.md), the default for choreography; the librosa-compatible
// tracker (audio/beat.h) stays for models and fixtures that depend on its exact output.
//
// 1. Alignment: librosa's onset envelope is shifted n_fft / (2 hop) frames late on top of the
//    centred STFT (audio/onset.h), so every librosa beat is ~46 ms late at the defaults. The
//    tracker reads the envelope that many frames earlier, refines each beat to the envelope's
//    peak (parabolic, sub-frame) and adds a small constant offset.
// 2. Tempo octave from the music, not a 120 BPM prior: the strongest autocorrelation lag in
//    [min_bpm, max_bpm] and its metrical relatives x1/3, x1/2, x2/3, x3/4, x4/3, x3/2, x2, x3 are
//    each tracked (Ellis 2007 dynamic programming at that fixed tempo) and scored by salience (the
//    envelope at their beats) times a comb (the autocorrelation at 1..4 times their lag) times a
//    wide log-normal tempo prior around 115 BPM (a tie-break); from the best, the tracker
//    moves to a candidate x2 or x3 faster while the beats in between are as strong as the beats
//    (classes by index mod 2 or 3 within subdivision_ratio) and still on onsets.
// 3. Over the beat network's activation, the tracked grid is continued to both ends of the song
//    while the activation holds beats there (the dynamic programme stops a beat or two short).
// 4. Over the activation, a switch of the tracked grid by half a beat within the song (the network
//    unsure between the beat and its off-beat for a section) is undone: the phase that lasts
//    longer is kept (repair_half_beat_switches).
// Pure function of its input; no state, deterministic, thread-safe.
#pragma once

#include <vector>

#include "audio/beat.h"

namespace m2d {

struct MusicalBeatConfig {
  int sample_rate = 22050;        // Hz of the signal the onset envelope came from, > 0
  int hop_length = 512;           // samples per onset frame, > 0
  int n_fft = 2048;               // of the spectrogram the envelope came from (the shift it undoes)
  bool librosa_centered = true;   // the envelope carries librosa's n_fft/(2 hop) frame shift
  double min_bpm = 55, max_bpm = 215;  // tempo search range, 0 < min_bpm < max_bpm
  double tightness = 100;         // of the dynamic programme, > 0
  double subdivision_ratio = 0.55;  // a level whose weaker beat class is below this share of the
                                    // stronger one is a subdivision, in (0, 1]
  double offset_seconds = 0.010;  // added to every beat time: the flux peak comes before the
                                  // attack's perceived onset (measured on MIDI renders, docs/beats.md)
  double activation_offset_seconds = 0.0;  // the same for the beat network's activation
  double bpm = 0;                 // > 0: use this tempo instead of choosing one
  bool network = true;            // track the beat network's activation (audio/beat_net.h) where
                                  // the analysis has a 128-band mel spectrogram; else the envelope
};

void validate(const MusicalBeatConfig& c);  // throws Error(bad_argument) naming the field

// The envelope with librosa's extra n_fft/(2 hop) frame shift undone (when librosa_centered):
// frame t then holds the flux between STFT frames t-1 and t. Zero-padded at the end.
std::vector<float> align_librosa_onset(const std::vector<float>& onset, const MusicalBeatConfig& config);

// onset: librosa's onset envelope [T] (audio/onset.h). Returns bpm (median of the beat
// intervals), frames (nearest frame of each beat) and times (sub-frame, seconds); the
// intermediates of BeatResult are left empty. An all-zero envelope gives no beats.
BeatResult track_beats_m2d(const std::vector<float>& onset, const MusicalBeatConfig& config = {});

// A tempo the tracker considered: a metrical level, tracked at that fixed tempo.
struct TempoCandidate {
  double bpm = 0;
  double salience_share = 0;  // mean activation at its beats / the most salient candidate's
  double comb = 0;            // autocorrelation at 1..4 times its lag / the strongest (>= 1e-3)
  double ratio2 = 0, ratio3 = 0;  // weakest / strongest beat class by index mod 2, mod 3
  bool even_double = false;   // a x2 candidate's beats are even (its ratio2 >= subdivision_ratio)
  double score = 0;           // the level choice's score
  bool chosen = false;
};

// The level choice's features of a candidate (the order of its learned weights).
std::vector<double> tempo_features(const TempoCandidate& candidate);

// The same tracker over the beat network's activation [T] (audio/beat_net.h: frame t centred at
// t * hop, no shift to undo), beats moved by activation_offset_seconds. The metrical level is
// the candidate (the strongest periodicity's relatives x1/3..x3 and twice each) with the best
// learned score; candidates, when given, receives them all.
BeatResult track_beats_activation(const std::vector<float>& activation, const MusicalBeatConfig& config = {},
                                  std::vector<TempoCandidate>* candidates = nullptr);

// Beat times (s, increasing) with every half-beat switch undone. A switch is a cluster of
// intervals each at least 15 % off the median interval (at most 2 regular ones between them, 6 in
// all) whose deviations add up to half a beat (0.35-0.65), with the 4 intervals before and the 4
// after at one tempo (medians within 6 %): the grid moved by half a beat, not a tempo change, a
// ritardando or jitter. The segments between switches alternate between two phases; the phase
// whose segments last longer is kept, and the other's spans are refilled on its grid (evenly
// between kept beats, by the median interval before the first or after the last). Times with no
// switch come back unchanged; fewer than 10 beats are never changed.
std::vector<double> repair_half_beat_switches(const std::vector<double>& times);

// How sure the learned level choice is of the metrical level it chose. The scores of
// track_beats_activation's candidates are a conditional logit's (fitted to pick the true tempo
// among a song's candidates), so their softmax is the probability of each candidate: `probability`
// sums it over the candidates within 4 % of the chosen tempo (one level, found twice), and
// `alternative_bpm` is the tempo of the best candidate outside them (0 when there is none): most
// often the chosen tempo x2 or x1/2, the reading to offer when the probability is low.
struct TempoLevelConfidence {
  double probability = 0;      // [0, 1]
  double alternative_bpm = 0;  // beats per minute, or 0
};
// No candidates, or none chosen: probability 0, no alternative.
TempoLevelConfidence tempo_level_confidence(const std::vector<TempoCandidate>& candidates);


}  // namespace m2d
