// Streamed audio decoding through libsndfile (WAV, FLAC, Ogg Vorbis, Opus, MP3 and whatever
// else the installed libsndfile reads), downmixed to mono the way librosa.load does it: float
// output of sf_readf_float (16-bit PCM / 32768, 24-bit / 2^23, Vorbis/Opus as the codec's float),
// then the plain float32 mean over channels, before any resampling.
//
// Memory is bounded: read() hands out at most `max_frames` mono samples per call.
// Not thread-safe (one decoder per thread); no global state.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace m2d {

struct AudioInfo {
  int sample_rate = 0;    // Hz, as the file says
  int channels = 0;
  int64_t frames = 0;     // as the file header says (0 when unknown, e.g. some MP3 streams)
  std::string format;     // e.g. "FLAC PCM_16", "OGG VORBIS", "WAV PCM_16"
  std::vector<std::string> warnings;  // after decoding: AudioDecoder::warnings() (a truncated file)
};

// The rates a file may declare; outside this the file is rejected as bad (a corrupt header is the
// likely cause, and resampling from 1 Hz or 10 MHz is not a meaningful request).
constexpr int kMinSampleRate = 1000;
constexpr int kMaxSampleRate = 768000;

class AudioDecoder {
 public:
  // Opens `path`. Throws Error(io_error) if it can't be opened, Error(bad_file) if libsndfile
  // doesn't recognise it or the header declares an absurd rate or channel count.
  explicit AudioDecoder(const std::string& path);
  // Decodes an image held in memory through libsndfile's virtual I/O (an embedder that receives
  // audio as bytes; the fuzzer). `data` is not copied and must outlive the decoder; `name`
  // stands for the path in messages. Throws Error(bad_file) as above.
  AudioDecoder(const std::string& name, const void* data, size_t bytes);
  ~AudioDecoder();
  AudioDecoder(const AudioDecoder&) = delete;
  AudioDecoder& operator=(const AudioDecoder&) = delete;

  const AudioInfo& info() const { return info_; }
  const std::string& path() const { return path_; }

  // Decodes up to `max_frames` frames into `dst` (mono, float32). Returns the number written;
  // 0 at the end. Throws Error(bad_file) on a decode error and on NaN/Inf samples, naming the
  // file and the index of the first bad frame.
  // A decode error after the first frames ends the stream instead (read as far as it goes, as
  // sox and ffmpeg do); warnings() then says so.
  size_t read(float* dst, size_t max_frames);
  int64_t frames_read() const { return frames_read_; }
  // Once read() has returned 0: what the file promised but did not hold, one message each naming
  // the file ("x.wav: truncated: the header promises 88200 frames (4.000 s), the file holds 44089
  // frames (2.000 s); read as far as it goes"). Empty for an intact file.
  std::vector<std::string> warnings() const;

 private:
  void finish_open(void* file, int sample_rate, int channels, int64_t frames, int format);

  struct Memory {  // the virtual-I/O cursor over the caller's bytes
    const unsigned char* data;
    int64_t size, pos;
  };
  std::string path_;
  AudioInfo info_;
  std::unique_ptr<Memory> memory_;  // null when decoding a file
  void* file_ = nullptr;       // SNDFILE*
  std::vector<float> interleaved_;
  int64_t frames_read_ = 0;
  int64_t promised_frames_ = 0;  // what the header says the file holds; 0: unknown
  bool ogg_without_end_ = false;  // an Ogg stream whose last page is missing: its length is unknown
  std::string stopped_by_;        // the decode error that ended the stream early, if one did
};

}  // namespace m2d
