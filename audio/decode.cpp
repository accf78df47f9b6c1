#include "audio/decode.h"

#include <sndfile.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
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
  finish_open(f, sfinfo.samplerate, sfinfo.channels, sfinfo.frames, sfinfo.format);
}

namespace {

// libsndfile virtual I/O over AudioDecoder::Memory (user_data).
template <class M>
sf_count_t mem_length(void* user) { return static_cast<M*>(user)->size; }
template <class M>
sf_count_t mem_tell(void* user) { return static_cast<M*>(user)->pos; }
template <class M>
sf_count_t mem_seek(sf_count_t offset, int whence, void* user) {
  M* m = static_cast<M*>(user);
  sf_count_t base = whence == SEEK_SET ? 0 : whence == SEEK_CUR ? m->pos : m->size;
  if ((offset > 0 && base > INT64_MAX - offset) || base + offset < 0) return -1;
  m->pos = base + offset;  // past the end is allowed, as for files; reads there return 0
  return m->pos;
}
template <class M>
sf_count_t mem_read(void* dst, sf_count_t count, void* user) {
  M* m = static_cast<M*>(user);
  if (count <= 0 || m->pos >= m->size) return 0;
  const sf_count_t n = std::min<sf_count_t>(count, m->size - m->pos);
  std::memcpy(dst, m->data + m->pos, static_cast<size_t>(n));
  m->pos += n;
  return n;
}
sf_count_t mem_write(const void*, sf_count_t, void*) { return 0; }

}  // namespace

AudioDecoder::AudioDecoder(const std::string& name, const void* data, size_t bytes)
    : path_(name), memory_(new Memory{static_cast<const unsigned char*>(data), static_cast<int64_t>(bytes), 0}) {
  SF_VIRTUAL_IO io{mem_length<Memory>, mem_seek<Memory>, mem_read<Memory>, mem_write, mem_tell<Memory>};
  SF_INFO sfinfo{};
  SNDFILE* f = sf_open_virtual(&io, SFM_READ, &sfinfo, memory_.get());
  if (!f) throw Error(Status::bad_file, name + ": not readable audio (libsndfile: " + sf_strerror(nullptr) + ")");
  finish_open(f, sfinfo.samplerate, sfinfo.channels, sfinfo.frames, sfinfo.format);
}

void AudioDecoder::finish_open(void* file, int sample_rate, int channels, int64_t frames, int format) {
  SNDFILE* f = static_cast<SNDFILE*>(file);
  const std::string& path = path_;
  SF_INFO sfinfo{};
  sfinfo.samplerate = sample_rate;
  sfinfo.channels = channels;
  file_ = f;
  info_.sample_rate = sample_rate;
  info_.channels = channels;
  // libsndfile says SF_COUNT_MAX when it cannot find the end (an Ogg stream cut short).
  info_.frames = frames > 0 && frames != SF_COUNT_MAX ? frames : 0;
  info_.format = format_name(format);
  promised_frames_ = info_.frames;
  ogg_without_end_ = frames == SF_COUNT_MAX && (format & SF_FORMAT_TYPEMASK) == SF_FORMAT_OGG;
  // A WAV / AIFF whose data chunk claims more bytes than the file has: libsndfile trims its frame
  // count to what is there and logs "data : <claimed> (should be <present>)"; the claim is the
  // header's promise.
  char log[4096] = {};
  sf_command(f, SFC_GET_LOG_INFO, log, sizeof log);
  for (const char* key : {"\ndata : ", "\nSSND : "}) {
    const char* at = std::strstr(log, key);
    long long claimed = 0, present = 0;
    if (at && std::sscanf(at + std::strlen(key), "%lld (should be %lld)", &claimed, &present) == 2 && present > 0 &&
        claimed > present && info_.frames > 0)
      promised_frames_ = static_cast<int64_t>(std::llround(static_cast<double>(info_.frames) * claimed / present));
  }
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
  while (done < max_frames && stopped_by_.empty()) {
    const size_t want = std::min(kChunkFrames, max_frames - done);
    const sf_count_t got = sf_readf_float(f, interleaved_.data(), static_cast<sf_count_t>(want));
    if (got < 0 || sf_error(f) != SF_ERR_NO_ERROR) {
      if (frames_read_ == 0)
        throw Error(Status::bad_file, path_ + ": decode error after frame 0 (" + std::string(sf_strerror(f)) + ")");
      stopped_by_ = sf_strerror(f);  // the frames before it are kept: the stream ends here
      break;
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

std::vector<std::string> AudioDecoder::warnings() const {
  auto frames_text = [&](int64_t n) {
    char t[32];
    std::snprintf(t, sizeof t, " (%.3f s)", static_cast<double>(n) / info_.sample_rate);
    return std::to_string(n) + " frames" + t;
  };
  std::vector<std::string> out;
  if (!stopped_by_.empty()) {
    out.push_back(path_ + ": truncated or damaged: decoding stopped after " + frames_text(frames_read_) +
                  (promised_frames_ > 0 ? " of the " + std::to_string(promised_frames_) + " the header promises" : "") +
                  " (" + stopped_by_ + "); read as far as it goes");
  } else if (promised_frames_ > frames_read_) {
    out.push_back(path_ + ": truncated: the header promises " + frames_text(promised_frames_) + ", the file holds " +
                  frames_text(frames_read_) + "; read as far as it goes");
  } else if (ogg_without_end_) {
    out.push_back(path_ + ": truncated: the Ogg stream has no final page; read as far as it goes: " +
                  frames_text(frames_read_));
  }
  return out;
}

}  // namespace m2d
