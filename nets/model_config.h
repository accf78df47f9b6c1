// Everything the weight file's metadata says about a model: the architecture's sizes (SPEC §2),
// the front-end settings and input normalisation it was trained with (SPEC §3), and identity.
// Defaults are the paper configuration. Keys in the file are "m2d.arch.*", "m2d.frontend.*",
// "m2d.input.*", "m2d.model.*" (weights_format.md lists every one with type, unit, default).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace m2d {

struct ArchConfig {
  int base_width = 64;                          // m2d.arch.base_width: stem channels; stage s has base*2^s planes
  std::array<int, 4> blocks = {3, 4, 6, 3};     // m2d.arch.blocks: bottlenecks per stage
  int expansion = 4;                            // m2d.arch.expansion: bottleneck expansion
  int embed_dim = 512;                          // m2d.arch.embed_dim: conv_6 output = width of u and f_t
  int predictor_hidden = 1024;                  // m2d.arch.predictor_hidden: Res-Att inner width
  int se_width = 16;                            // m2d.arch.se_width: Res-Att gate bottleneck
  int resatt_blocks = 3;                        // m2d.arch.resatt_blocks
  bool resatt_shortcut = true;                  // m2d.arch.resatt_shortcut: y = x + h*s (else y = h*s)
  int num_classes = 1101;                       // m2d.arch.num_classes: K dance phrases
  bool has_decoder_mel = true;                  // m2d.arch.decoders bit 0: D1
  bool has_decoder_melody = true;               // bit 1: D2
  bool has_decoder_rhythm = true;               // bit 2: D3
  int input_frames = 128;                       // m2d.arch.input_frames: T (height); fixed 128 in v1
  int input_bands = 128;                        // m2d.arch.input_bands: F (width) = n_mels

  // Derived widths. D1 channels: embed * {1,1,1/2,1/2,1/4,1/4,1/8}; D2/D3: embed * {1,1/2,...,1/16}.
  int trunk_out() const { return base_width * 8 * expansion; }  // 2048 for the paper
};

struct FrontendConfig {
  int sample_rate = 22050;          // m2d.frontend.sample_rate, Hz
  int n_fft = 2048;                 // m2d.frontend.n_fft, samples
  int hop_length = 512;             // m2d.frontend.hop_length, samples
  int n_mels = 128;                 // m2d.frontend.n_mels
  float fmin = 0.f;                 // m2d.frontend.fmin, Hz
  float fmax = 0.f;                 // m2d.frontend.fmax, Hz; 0 = sample_rate/2
  float power = 2.f;                // m2d.frontend.power
  bool center = true;               // m2d.frontend.center
  std::string mel_scale = "slaney"; // m2d.frontend.mel_scale: "slaney" | "htk"
  std::string mel_norm = "slaney";  // m2d.frontend.mel_norm: "slaney" | "none"
  float amin = 1e-10f;              // m2d.frontend.amin (power_to_db)
  float top_db = 80.f;              // m2d.frontend.top_db; <= 0 disables
  std::string db_ref = "max";       // m2d.frontend.db_ref: "max" (per song) | "one"
};

struct InputConfig {
  float norm_offset = -40.f;        // m2d.input.norm_offset: x = (dB - offset) / scale
  float norm_scale = 40.f;          // m2d.input.norm_scale
  std::string time_resize = "linear_half_pixel";  // m2d.input.time_resize (torch interpolate linear, align_corners=False)
};

struct ModelConfig {
  ArchConfig arch;
  FrontendConfig frontend;
  InputConfig input;
  std::string model_id = "unnamed";            // m2d.model.id
  std::vector<std::string> dance_ids;          // m2d.model.dance_ids: K entries (or empty)
  std::vector<std::string> dance_names;        // m2d.model.dance_names: K entries (or empty)
  std::vector<int> dance_beats;                // m2d.model.dance_beats: length of each dance phrase in beats (or empty)
};

// The small configuration tests and the demo use (same code paths, seconds not minutes).
ModelConfig small_model_config(int num_classes = 16);

}  // namespace m2d
