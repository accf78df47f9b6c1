// The encoder input of a music phrase (SPEC §2-§3): its mel frames, resized on the time axis to
// `frames` rows by linear interpolation with half-pixel centres (exactly
// torch.nn.functional.interpolate(mode="linear", align_corners=False), float arithmetic), then
// normalised x = (dB - offset) / scale. Layout [frames (time, height) x n_mels (width)], row-major,
// i.e. one [1, T, F] slice of the encoder's [N, 1, T, F] input. phrase/ never includes nets/: the
// caller copies offset and scale from the model's InputConfig into PhraseTensorConfig.
#pragma once

#include <vector>

#include <Eigen/Dense>

#include "phrase/phrase_cut.h"

namespace m2d {

struct PhraseTensorConfig {
  int frames = 128;            // T, output rows, >= 1
  float norm_offset = -40.f;   // m2d.input.norm_offset
  float norm_scale = 40.f;     // m2d.input.norm_scale, != 0
  int sample_rate = 22050;     // Hz, of the mel frames
  int hop_length = 512;        // samples per mel frame
};

void validate(const PhraseTensorConfig& cfg);  // throws Error(bad_argument)

// Linear time resize of src rows [src_rows x cols] (row-major) to dst [dst_rows x cols].
void resize_time_linear(const float* src, int src_rows, int cols, float* dst, int dst_rows);

// The mel frames [first, last) of a phrase spanning [start, end) seconds: frame f is at
// f * hop / sr; first = round(start * sr / hop), last = round(end * sr / hop), clamped to the
// spectrogram and at least one frame long.
void phrase_frames(double start, double end, int n_frames, const PhraseTensorConfig& cfg, int* first, int* last);

// Every phrase's input, concatenated: [phrases.size() x frames x n_mels]. mel_db is the
// spectrogram in dB (power_to_db, ref max) as [n_mels x n_frames] (librosa's orientation).
// Throws Error(bad_argument) for an empty spectrogram.
std::vector<float> phrase_tensors(const Eigen::MatrixXf& mel_db, const std::vector<Phrase>& phrases,
                                  const PhraseTensorConfig& cfg);

}  // namespace m2d
