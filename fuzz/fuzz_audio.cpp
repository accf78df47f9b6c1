// libFuzzer target: the audio path on bytes in memory: AudioDecoder over libsndfile's virtual
// I/O (every container and codec the installed libsndfile reads), downmix, resampling to
// 22050 Hz, then the whole front end (STFT, mel, dB, onset, tempo, beats). It follows
// audio/analysis.cpp's load_audio, with the decoded length capped at kMaxSeconds so that one
// input stays well under the 10 s per-input limit. The last input byte is a control byte:
// bit 0 picks the soxr resampler over kaiser_best (librosa's; slow for odd rate ratios).
// Anything but a result or an m2d::Error(bad_file) is a finding.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "audio/analysis.h"
#include "audio/decode.h"
#include "audio/resample.h"
#include "common/error.h"

namespace {
constexpr double kMaxSeconds = 1.5;
constexpr size_t kChunk = 4096;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t control = data[size - 1];
  try {
    m2d::AudioDecoder dec("fuzz.audio", data, size - 1);
    const m2d::AudioInfo info = dec.info();
    if (info.sample_rate < m2d::kMinSampleRate || info.channels < 1) std::abort();  // the decoder promised to refuse these
    m2d::AnalysisConfig config;
    config.threads = 1;
    config.keep_samples = false;
    config.resampler = (control & 1) ? m2d::ResamplerKind::soxr : m2d::ResamplerKind::kaiser_best;
    const size_t max_frames = static_cast<size_t>(kMaxSeconds * info.sample_rate);
    std::vector<float> native, chunk(kChunk);
    while (native.size() < max_frames) {
      const size_t got = dec.read(chunk.data(), std::min(kChunk, max_frames - native.size()));
      if (!got) break;
      native.insert(native.end(), chunk.data(), chunk.data() + got);
    }
    for (float v : native)
      if (!std::isfinite(v)) std::abort();  // read() refuses non-finite samples
    if (native.empty()) return 0;            // analysis.cpp refuses this with "contains no audio frames"
    std::vector<float> y;
    if (info.sample_rate != config.sample_rate) {
      m2d::ResamplerConfig rc;
      rc.sample_rate_in = info.sample_rate;
      rc.sample_rate_out = config.sample_rate;
      rc.kind = config.resampler;
      m2d::Resampler rs(rc);
      rs.push(native.data(), native.size(), y);
      rs.finish(y);
      if (y.empty()) return 0;  // too few frames to resample: analysis.cpp's bad_file
    } else {
      y = std::move(native);
    }
    const m2d::AnalysisResult r = m2d::analyze_samples(std::move(y), config);
    for (double t : r.beats.times)
      if (!(t >= 0 && t <= r.duration + 1)) std::abort();
  } catch (const m2d::Error& e) {
    if (e.status() != m2d::Status::bad_file) std::abort();
  }
  return 0;
}
