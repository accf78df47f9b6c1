// The beat network (docs/beats.md): per frame of a song, how likely a beat and a downbeat fall
// on it, from pooled mel-band onsets and levels. An ensemble of three temporal convolution
// networks of one recipe, trained with different seeds (an input convolution, residual blocks of
// dilated convolutions 1..64 frames apart: +-2.9 s of context, two 1x1 heads), by
// tools/beat_net/train_beat_net.py on songs whose beats are known (MIDI renders of generated songs
// and grooves, MMA arrangements and game music; synthetic click and drum songs; none of the
// development set); their 3 x 32 k weights are compiled in (audio/beat_net_member_*.inc) and the
// activation is their mean. The m2d tracker (audio/beat_tracker.h) tracks this activation instead
// of the onset envelope: the envelope rises on every note, the activation on the notes that carry
// the beat (kick and snare against hi-hat and off-beat comping).
// Pure functions; deterministic, thread-safe.
#pragma once

#include <vector>

#include "audio/mel.h"

namespace m2d {

// The network reads a 128-band mel spectrogram; other band counts have no activation.
constexpr int kBeatNetMels = 128;

// [T, 2 * bands] row-major: per frame and pooled band (8 mel bands each) the rise in dB from the
// previous frame over the song's mean rise, then the level (0 at 80 dB below the song's loudest
// pooled band-frame, 1 at it). mel_power: [128, T] mel power spectrogram. Throws
// Error(bad_argument) for another band count.
std::vector<float> beat_net_features(const Matrix& mel_power);

struct BeatActivation {
  std::vector<float> beat;      // [T] in (0, 1): a beat at frame t (centred at t * hop)
  std::vector<float> downbeat;  // [T] in (0, 1): a downbeat at frame t
};

// The network over a [128, T] mel power spectrogram: the mean of its members' activations, on up to
// `threads` threads (one member each); the same on any thread count. Throws Error(bad_argument)
// for another band count.
BeatActivation beat_activation(const Matrix& mel_power, int threads = 1);

}  // namespace m2d
