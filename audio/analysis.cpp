#include "audio/analysis.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>

#include "audio/beat_net.h"
#include "common/error.h"
#include "common/version.h"

namespace m2d {
namespace {

constexpr size_t kDecodeChunk = 65536;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

MelConfig mel_config(const AnalysisConfig& c) {
  MelConfig m = c.mel;
  m.sample_rate = c.sample_rate;
  return m;
}

}  // namespace

const char* beat_tracker_name(BeatTracker t) { return t == BeatTracker::m2d ? "m2d" : "librosa"; }

BeatTracker parse_beat_tracker(const std::string& name) {
  if (name == "m2d") return BeatTracker::m2d;
  if (name == "librosa") return BeatTracker::librosa;
  throw Error(Status::bad_argument, "beats: tracker '" + name + "' is not m2d or librosa");
}

void validate(const AnalysisConfig& c) {
  if (c.sample_rate < kMinSampleRate || c.sample_rate > kMaxSampleRate)
    throw Error(Status::bad_argument, "analysis: sample_rate = " + std::to_string(c.sample_rate) + " Hz is not within [" +
                                          std::to_string(kMinSampleRate) + ", " + std::to_string(kMaxSampleRate) + "]");
  if (c.threads < 1) throw Error(Status::bad_argument, "analysis: threads = " + std::to_string(c.threads) + " is not >= 1");
  MelSpectrogram check_mel(mel_config(c));  // throws on a bad mel config
  (void)check_mel;
  if (c.onset.lag < 1) throw Error(Status::bad_argument, "onset: lag = " + std::to_string(c.onset.lag) + " is not >= 1");
  if (!(c.beat.tightness > 0)) throw Error(Status::bad_argument, "beat: tightness = " + std::to_string(c.beat.tightness) + " is not > 0");
  if (!(c.beat.tempo.start_bpm > 0)) throw Error(Status::bad_argument, "tempo: start_bpm = " + std::to_string(c.beat.tempo.start_bpm) + " is not > 0");
  if (!(c.beat.tempo.std_bpm > 0)) throw Error(Status::bad_argument, "tempo: std_bpm = " + std::to_string(c.beat.tempo.std_bpm) + " is not > 0");
  if (!(c.beat.tempo.ac_size > 0)) throw Error(Status::bad_argument, "tempo: ac_size = " + std::to_string(c.beat.tempo.ac_size) + " is not > 0");
  validate(c.m2d_beat);
  validate(c.meter);
  if (!(c.db.amin > 0)) throw Error(Status::bad_argument, "power_to_db: amin = " + std::to_string(c.db.amin) + " is not > 0");
}

namespace {

// The resampler's share of loading, timed chunk by chunk (decode a chunk, resample it, repeat).
struct LoadTimes {
  double resample = 0, resample_cpu = 0;  // seconds; decoding is the rest of loading
};

std::vector<float> load_decoded(AudioDecoder& dec, const std::string& path, const AnalysisConfig& c, AudioInfo* native,
                                LoadTimes* times = nullptr) {
  const AudioInfo info = dec.info();
  if (native) *native = info;
  std::vector<float> y;
  std::vector<float> chunk(kDecodeChunk);
  const bool resample = info.sample_rate != c.sample_rate;
  const double ratio = static_cast<double>(c.sample_rate) / info.sample_rate;
  // The header's frame count is a hint (MP3 estimates it, a corrupt header may say anything):
  // reserve at most an hour up front and let the vector grow past that.
  if (info.frames > 0) {
    const double hint = std::min(std::ceil(static_cast<double>(info.frames) * ratio), 3600.0 * c.sample_rate);
    y.reserve(static_cast<size_t>(hint) + 16);
  }
  LoadTimes local;
  LoadTimes& lt = times ? *times : local;
  auto timed = [](double& wall, double& cpu, auto&& body) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpu_now();
    auto r = body();
    wall += seconds_since(t0);
    cpu += cpu_now() - c0;
    return r;
  };
  auto read = [&] { return dec.read(chunk.data(), chunk.size()); };
  if (!resample) {
    for (;;) {
      const size_t got = read();
      if (!got) break;
      y.insert(y.end(), chunk.data(), chunk.data() + got);
    }
  } else {
    ResamplerConfig rc;
    rc.sample_rate_in = info.sample_rate;
    rc.sample_rate_out = c.sample_rate;
    rc.kind = c.resampler;
    // One thread: a decode chunk is ~30k outputs, and a parallel region per chunk cost more
    // (thread wake-ups, spinning while the decoder runs) than it saved: measured 0.08 s CPU
    // single-threaded vs 0.9 s with 2 threads for 3 minutes of 44.1 kHz on a loaded machine.
    rc.threads = 1;
    const auto r0 = std::chrono::steady_clock::now();
    const double rc0 = cpu_now();
    Resampler rs(rc);  // builds its filter table: part of resampling
    lt.resample += seconds_since(r0);
    lt.resample_cpu += cpu_now() - rc0;
    for (;;) {
      const size_t got = read();
      if (!got) break;
      timed(lt.resample, lt.resample_cpu, [&] { rs.push(chunk.data(), got, y); return 0; });
    }
    timed(lt.resample, lt.resample_cpu, [&] { rs.finish(y); return 0; });
  }
  const int64_t n_in = dec.frames_read();
  if (n_in == 0) throw Error(Status::bad_file, path + ": contains no audio frames");
  if (native) {
    // Named by the file's name only: the warnings go into outputs, which carry no folder.
    const std::string file = std::filesystem::path(path).filename().string();
    for (std::string w : dec.warnings()) {
      if (w.compare(0, path.size(), path) == 0) w = file + w.substr(path.size());
      native->warnings.push_back(std::move(w));
    }
  }
  if (resample) {
    if (y.empty())
      throw Error(Status::bad_file, path + ": " + std::to_string(n_in) + " frames at " + std::to_string(info.sample_rate) +
                                        " Hz are too few to resample to " + std::to_string(c.sample_rate) + " Hz");
    // librosa.resample then util.fix_length(y, ceil(n * ratio)) (ratio in float64, as librosa).
    const size_t want = static_cast<size_t>(std::ceil(static_cast<double>(n_in) * ratio));
    y.resize(want, 0.f);
  }
  return y;
}

// Decoding is what loading spent outside the resampler (the downmix and the copies included).
void set_load_times(AnalysisResult& r, double wall, double cpu, const LoadTimes& lt) {
  r.seconds.load = wall;
  r.cpu_seconds.load = cpu;
  r.seconds.resample = lt.resample;
  r.cpu_seconds.resample = lt.resample_cpu;
  r.seconds.decode = std::max(0.0, wall - lt.resample);
  r.cpu_seconds.decode = std::max(0.0, cpu - lt.resample_cpu);
}

}  // namespace

std::vector<float> load_audio(const std::string& path, const AnalysisConfig& c, AudioInfo* native) {
  AudioDecoder dec(path);
  return load_decoded(dec, path, c, native);
}

AnalysisResult analyze_samples(std::vector<float> y, const AnalysisConfig& c) {
  validate(c);
  AnalysisResult r;
  r.sample_rate = c.sample_rate;
  r.n_samples = static_cast<int64_t>(y.size());
  r.duration = static_cast<double>(y.size()) / c.sample_rate;
  r.hop_length = c.mel.hop_length;
  if (y.empty()) throw Error(Status::bad_argument, "analysis: no samples");
  for (size_t i = 0; i < y.size(); ++i)
    if (!std::isfinite(y[i])) throw Error(Status::bad_argument, "analysis: sample " + std::to_string(i) + " is not finite");
  auto t0 = std::chrono::steady_clock::now();
  double c0 = cpu_now();
  const MelSpectrogram mel(mel_config(c));
  r.mel = mel.compute(y.data(), static_cast<int64_t>(y.size()), c.threads);
  r.seconds.mel = seconds_since(t0);
  r.cpu_seconds.mel = cpu_now() - c0;
  t0 = std::chrono::steady_clock::now();
  c0 = cpu_now();
  OnsetConfig oc = c.onset;
  oc.n_fft = c.mel.n_fft;
  oc.hop_length = c.mel.hop_length;
  Matrix onset_db;
  if (oc.amin == c.db.amin && oc.top_db == c.db.top_db) {  // the defaults: one log10 pass for both
    DbViews v = power_to_db_views(r.mel, c.db);
    r.mel_db = std::move(v.with_ref);
    onset_db = std::move(v.ref_one);
  } else {
    r.mel_db = power_to_db(r.mel, c.db);
    DbConfig odb;
    odb.ref_max = false;
    odb.amin = oc.amin;
    odb.top_db = oc.top_db;
    onset_db = power_to_db(r.mel, odb);
  }
  r.seconds.mel_db = seconds_since(t0);
  r.cpu_seconds.mel_db = cpu_now() - c0;
  t0 = std::chrono::steady_clock::now();
  c0 = cpu_now();
  r.onset = onset_strength_from_db(onset_db, oc);
  r.seconds.onset = seconds_since(t0);
  r.cpu_seconds.onset = cpu_now() - c0;
  t0 = std::chrono::steady_clock::now();
  c0 = cpu_now();
  r.beat_tracker = c.beat_tracker;
  if (c.beat_tracker == BeatTracker::librosa) {
    BeatConfig bc = c.beat;
    bc.tempo.sample_rate = c.sample_rate;
    bc.tempo.hop_length = c.mel.hop_length;
    bc.tempo.threads = c.threads;
    r.beats = beat_track(r.onset, bc);
  } else {
    MusicalBeatConfig mc = c.m2d_beat;
    mc.sample_rate = c.sample_rate;
    mc.hop_length = c.mel.hop_length;
    mc.n_fft = c.mel.n_fft;
    mc.librosa_centered = c.onset.center;
    if (mc.network && r.mel.rows == kBeatNetMels) {
      r.activation = beat_activation(r.mel, c.threads);
      r.beats = track_beats_activation(r.activation.beat, mc, &r.tempo_candidates);
      r.tempo_level = tempo_level_confidence(r.tempo_candidates);
    } else {
      r.beats = track_beats_m2d(r.onset, mc);
    }
    MeterConfig tc = c.meter;
    tc.sample_rate = c.sample_rate;
    tc.hop_length = c.mel.hop_length;
    r.bars = track_bars(r.mel, align_librosa_onset(r.onset, mc), r.beats.frames, r.beats.times, tc, r.activation.downbeat);
  }
  r.seconds.beats = seconds_since(t0);
  r.cpu_seconds.beats = cpu_now() - c0;
  if (c.keep_samples) r.samples = std::move(y);
  r.resampler = "none";
  return r;
}

AnalysisResult analyze_file(const std::string& path, const AnalysisConfig& c) {
  validate(c);
  AudioInfo native;
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = cpu_now();
  LoadTimes lt;
  AudioDecoder dec(path);
  std::vector<float> y = load_decoded(dec, path, c, &native, &lt);
  const double load_seconds = seconds_since(t0), load_cpu = cpu_now() - c0;
  AnalysisResult r = analyze_samples(std::move(y), c);
  set_load_times(r, load_seconds, load_cpu, lt);
  r.source = path;
  r.native = native;
  r.resampled = native.sample_rate != c.sample_rate;
  r.resampler = r.resampled ? resampler_name(c.resampler) : "none";
  return r;
}

AnalysisResult analyze_memory(const std::string& name, const void* data, size_t bytes, const AnalysisConfig& c) {
  validate(c);
  AudioInfo native;
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = cpu_now();
  LoadTimes lt;
  AudioDecoder dec(name, data, bytes);
  std::vector<float> y = load_decoded(dec, name, c, &native, &lt);
  const double load_seconds = seconds_since(t0), load_cpu = cpu_now() - c0;
  AnalysisResult r = analyze_samples(std::move(y), c);
  set_load_times(r, load_seconds, load_cpu, lt);
  r.source = name;
  r.native = native;
  r.resampled = native.sample_rate != c.sample_rate;
  r.resampler = r.resampled ? resampler_name(c.resampler) : "none";
  return r;
}

void add_analysis_stages(Profile* profile, const AnalysisResult& r) {
  if (!profile) return;
  const AnalysisResult::Timings &w = r.seconds, &c = r.cpu_seconds;
  profile->add("decode", w.decode, c.decode);
  profile->add("resample", w.resample, c.resample);
  profile->add("STFT/mel", w.mel + w.mel_db, c.mel + c.mel_db);
  profile->add("onset/beats", w.onset + w.beats, c.onset + c.beats);
}

nlohmann::json analysis_json(const AnalysisResult& r) {
  nlohmann::json j;
  j["format"] = "m2d-analysis";
  j["version"] = formats::analysis;
  j["source"] = std::filesystem::path(r.source).filename().string();  // no folder: outputs carry no path of the machine
  j["sample_rate"] = r.sample_rate;
  j["duration"] = r.duration;
  j["n_samples"] = r.n_samples;
  j["hop_length"] = r.hop_length;
  j["n_frames"] = r.mel.cols;
  j["tempo"] = r.beats.bpm;
  j["beats"] = r.beats.times;
  j["beat_frames"] = r.beats.frames;
  if (r.beat_tracker == BeatTracker::m2d) {  // the librosa path writes exactly what it always did
    j["beat_tracker"] = beat_tracker_name(r.beat_tracker);
    j["downbeats"] = r.bars.downbeats;
    j["beat_positions"] = r.bars.positions;
    j["meter"] = r.bars.meter;
    j["meter_confidence"] = r.bars.confidence;
    // The level choice's confidence, where the beat network's learned choice made it (null on the
    // envelope path: its hand-set rules have no probability).
    const auto& level = r.tempo_level;
    j["tempo_confidence"] = level ? nlohmann::json(level->probability) : nlohmann::json(nullptr);
    j["tempo_alternative"] = level && level->alternative_bpm > 0 ? nlohmann::json(level->alternative_bpm) : nlohmann::json(nullptr);
  }
  j["native"] = {{"sample_rate", r.native.sample_rate},
                 {"channels", r.native.channels},
                 {"frames", r.native.frames},
                 {"format", r.native.format}};
  j["warnings"] = r.native.warnings;
  j["resampled"] = r.resampled;
  j["resampler"] = r.resampler;
  j["downmix"] = r.native.channels > 1 ? "mean of channels" : "none";
  for (const auto& [key, t] : {std::make_pair("seconds", &r.seconds), std::make_pair("cpu_seconds", &r.cpu_seconds)}) {
    j[key] = {{"load", t->load}, {"mel", t->mel}, {"mel_db", t->mel_db}, {"onset", t->onset}, {"beats", t->beats},
              {"front_end", t->load + t->mel + t->mel_db + t->onset + t->beats}};
  }
  return j;
}

}  // namespace m2d
