#include "audio/decode.h"

#include <sndfile.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

std::string format_name(int format) {
  SF_FORMAT_INFO major{}, sub{};
  major.format = format & SF_FORMAT_TYPEMASK;
  sub.format = format & SF_FORMAT_SUBMASK;
  std::string out;
  if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &major, sizeof(major)) == 0 && major.extension)
    out = major.extension;
  else
    out = "format 0x" + std::to_string(major.format);
  for (char& c : out) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &sub, sizeof(sub)) == 0 && sub.name) out += std::string(" ") + sub.name;
  return out;
}

constexpr size_t kChunkFrames = 16384;
constexpr int kMaxChannels = 64;

}  // namespace

AudioDecoder::AudioDecoder(const std::string& path) : path_(path) {
  SF_INFO sfinfo{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &sfinfo);
  if (!f) {
    std::FILE* probe = std::fopen(path.c_str(), "rb");
    if (!probe) throw Error(Status::io_error, path + ": cannot open for reading");
    std::fclose(probe);
    throw Error(Status::bad_file, path + ": not a readable audio file (libsndfile: " + sf_strerror(nullptr) + ")");
  }
  file_ = f;
  info_.sample_rate = sfinfo.samplerate;
  info_.channels = sfinfo.channels;
  info_.frames = sfinfo.frames > 0 ? static_cast<int64_t>(sfinfo.frames) : 0;
  info_.format = format_name(sfinfo.format);
  if (sfinfo.samplerate < kMinSampleRate || sfinfo.samplerate > kMaxSampleRate) {
    sf_close(f);
    file_ = nullptr;
    throw Error(Status::bad_file, path + ": sample rate " + std::to_string(sfinfo.samplerate) +
                                      " Hz is not within [" + std::to_string(kMinSampleRate) + ", " +
                                      std::to_string(kMaxSampleRate) + "]");
  }
  if (sfinfo.channels < 1 || sfinfo.channels > kMaxChannels) {
    sf_close(f);
    file_ = nullptr;
    throw Error(Status::bad_file, path + ": " + std::to_string(sfinfo.channels) + " channels is not within [1, " +
                                      std::to_string(kMaxChannels) + "]");
  }
  // librosa (soundfile) reads floats with libsndfile's default normalisation (PCM / 2^(bits-1));
  // state it rather than rely on the default.
  sf_command(f, SFC_SET_NORM_FLOAT, nullptr, SF_TRUE);
  interleaved_.resize(kChunkFrames * static_cast<size_t>(info_.channels));
}

AudioDecoder::~AudioDecoder() {
  if (file_) sf_close(static_cast<SNDFILE*>(file_));
}

size_t AudioDecoder::read(float* dst, size_t max_frames) {
  SNDFILE* f = static_cast<SNDFILE*>(file_);
  const int ch = info_.channels;
  size_t done = 0;
  while (done < max_frames) {
    const size_t want = std::min(kChunkFrames, max_frames - done);
    const sf_count_t got = sf_readf_float(f, interleaved_.data(), static_cast<sf_count_t>(want));
    if (got < 0 || sf_error(f) != SF_ERR_NO_ERROR) {
      throw Error(Status::bad_file, path_ + ": decode error after frame " + std::to_string(frames_read_) + " (" +
                                        sf_strerror(f) + ")");
    }
    if (got == 0) break;
    const float* src = interleaved_.data();
    float* out = dst + done;
    for (sf_count_t i = 0; i < got; ++i) {
      // float32 sum over channels in channel order, then one division: numpy's mean(axis=0).
      float s = src[i * ch];
      for (int c = 1; c < ch; ++c) s += src[i * ch + c];
      if (ch > 1) s /= static_cast<float>(ch);
      if (!std::isfinite(s)) {
        throw Error(Status::bad_file, path_ + ": sample " + std::to_string(frames_read_ + i) +
                                          " is not finite (NaN or Inf); refusing to analyse it");
      }
      out[i] = s;
    }
    done += static_cast<size_t>(got);
    frames_read_ += got;
  }
  return done;
}

}  // namespace m2d
