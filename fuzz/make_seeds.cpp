// Writes the generated seeds of fuzz/corpus/weight_file/ (the smallest valid models: every
// decoder present or none, f32/f16/bf16, with and without a transition matrix) and
// fuzz/corpus/audio/ (short clips in the containers and codecs libsndfile writes), each
// followed by its fuzz target's control byte. Regenerate with
//   cmake --build build-fuzz --target m2d-fuzz-seeds && build-fuzz/fuzz/m2d-fuzz-seeds fuzz/corpus
#include <sndfile.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "nets/model.h"
#include "nets/model_config.h"
#include "nets/weight_file.h"

namespace {

m2d::ModelConfig tiny(bool decoders) {
  m2d::ModelConfig c;
  c.arch.base_width = 1;
  c.arch.blocks = {1, 1, 1, 1};
  c.arch.expansion = 1;
  c.arch.embed_dim = 16;
  c.arch.predictor_hidden = 4;
  c.arch.se_width = 2;
  c.arch.resatt_blocks = 1;
  c.arch.num_classes = 3;
  c.arch.has_decoder_mel = c.arch.has_decoder_melody = c.arch.has_decoder_rhythm = decoders;
  c.model_id = "fuzz-seed";
  c.dance_ids = {"a", "b", "c"};
  c.dance_names = {"A", "B", "C"};
  c.dance_beats = {4, 8, 6};
  return c;
}

void write_seed(const std::string& dir, const std::string& name, const m2d::ModelConfig& config, m2d::DType dtype,
                bool transition, unsigned char control) {
  m2d::WeightWriter w(config);
  float x = 0.01f;
  for (const m2d::TensorSpec& t : m2d::expected_tensors(config)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    for (float& f : v) f = (x = x * 1.7f - static_cast<int>(x * 1.7f)) - 0.5f;  // deterministic, in [-0.5, 0.5)
    if (t.name.find("running_var") != std::string::npos)
      for (float& f : v) f = 1.f;
    w.add(t.name, t.shape, v.data(), dtype);
  }
  if (transition) {
    const int k = config.arch.num_classes;
    std::vector<float> m(static_cast<size_t>(k) * k, 1.f / k);
    w.add("transition", {k, k}, m.data());
  }
  const std::string tmp = dir + "/" + name + ".m2dw.tmp";
  w.write(tmp);
  m2d::Model model(m2d::WeightFile::open(tmp));  // a seed that doesn't open is no seed
  std::string bytes = m2d::read_file(tmp);
  std::remove(tmp.c_str());
  bytes += static_cast<char>(control);
  m2d::write_file_atomic(dir + "/" + name, bytes);
}

// A clip with a pulse (a decaying 880 Hz burst every 0.25 s) so that onsets and beats exist.
void write_audio_seed(const std::string& dir, const std::string& name, int format, int rate, int channels, double seconds,
                      unsigned char control) {
  const std::string tmp = dir + "/" + name + ".tmp";
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = channels;
  info.format = format;
  SNDFILE* f = sf_open(tmp.c_str(), SFM_WRITE, &info);
  if (!f) throw m2d::Error(m2d::Status::io_error, tmp + ": libsndfile cannot write it: " + sf_strerror(nullptr));
  const int frames = static_cast<int>(seconds * rate);
  std::vector<float> x(static_cast<size_t>(frames) * channels);
  for (int i = 0; i < frames; ++i) {
    const double t = static_cast<double>(i) / rate, in_beat = std::fmod(t, 0.25);
    const float v = static_cast<float>(0.6 * std::exp(-in_beat * 30) * std::sin(2 * M_PI * 880 * t));
    for (int c = 0; c < channels; ++c) x[static_cast<size_t>(i) * channels + c] = v * (c + 1) / channels;
  }
  sf_writef_float(f, x.data(), frames);
  sf_close(f);
  std::string bytes = m2d::read_file(tmp);
  std::remove(tmp.c_str());
  bytes += static_cast<char>(control);
  m2d::write_file_atomic(dir + "/" + name, bytes);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: m2d-fuzz-seeds CORPUS_DIR (writes weight_file/ and audio/ in it)\n");
    return 2;
  }
  try {
    const std::string weights = std::string(argv[1]) + "/weight_file", audio = std::string(argv[1]) + "/audio";
    write_audio_seed(audio, "wav_pcm16_mono_8k", SF_FORMAT_WAV | SF_FORMAT_PCM_16, 8000, 1, 0.3, 1);
    write_audio_seed(audio, "wav_float_3ch_11k", SF_FORMAT_WAVEX | SF_FORMAT_FLOAT, 11025, 3, 0.2, 1);
    write_audio_seed(audio, "flac_16k_stereo", SF_FORMAT_FLAC | SF_FORMAT_PCM_16, 16000, 2, 0.4, 0);
    write_audio_seed(audio, "ogg_vorbis_22k", SF_FORMAT_OGG | SF_FORMAT_VORBIS, 22050, 1, 0.5, 0);
    write_audio_seed(audio, "aiff_pcm24_12k", SF_FORMAT_AIFF | SF_FORMAT_PCM_24, 12000, 1, 0.25, 1);
    write_audio_seed(audio, "au_ulaw_8k", SF_FORMAT_AU | SF_FORMAT_ULAW, 8000, 1, 0.3, 1);
    write_audio_seed(audio, "wav_pcm16_22k_exact", SF_FORMAT_WAV | SF_FORMAT_PCM_16, 22050, 1, 0.2, 0);
    const std::string& dir = weights;
    write_seed(dir, "tiny_f32", tiny(false), m2d::DType::f32, false, 0);
    write_seed(dir, "tiny_f16_transition_copy", tiny(false), m2d::DType::f16, true, 2);
    write_seed(dir, "tiny_bf16_decoders", tiny(true), m2d::DType::bf16, false, 0);
    write_seed(dir, "tiny_f32_raw_checksum", tiny(false), m2d::DType::f32, true, 1);
  } catch (const m2d::Error& e) {
    std::fprintf(stderr, "m2d-fuzz-seeds: %s\n", e.what());
    return m2d::exit_code(e.status());
  }
  return 0;
}
