// m2d-embed: each music phrase's embedding u (E runs once per phrase), as the JSONL that
// m2d-coascent reads (docs/training.md), so training never touches audio again.
//   m2d-embed --model FILE --out DIR AUDIO...
//     per song: analysis, structure, phrases and phrase tensors exactly as m2d-infer's pipeline
//     (dance/pipeline.cpp) makes them, then E. Writes DIR/embeddings.jsonl, one line per phrase:
//     {"song", "index", "start", "end", "u": [E floats]}, songs in argument order.
//   m2d-embed --model FILE --out DIR --phrase-tensor X.npy [--song NAME]
//     X: [N, 1, input_frames, input_bands] phrase tensors of one song, in order (times are 0).
// Exit 1 when some songs failed (the others are written). Errors: "m2d-embed: <message>".
#include <CLI/CLI.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "audio/melody.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/pipeline.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "phrase/phrase_cut.h"
#include "phrase/phrase_tensor.h"
#include "phrase/segment.h"
#include "tools/tool_main.h"
#include "train/phrase_jsonl.h"

namespace {

using namespace m2d;

struct Options {
  std::string model, out_dir, phrase_tensor, song;
  std::vector<std::string> audio;
  int threads = 2;
};

Eigen::MatrixXf to_eigen(const Matrix& m) {
  Eigen::MatrixXf out(m.rows, m.cols);
  for (int64_t r = 0; r < m.rows; ++r)
    for (int64_t c = 0; c < m.cols; ++c) out(r, c) = m.at(r, c);
  return out;
}

// Phrase tensors [n,1,T,F] and phrase times of one song, as the inference pipeline cuts them.
std::vector<float> song_phrases(const std::string& path, const ModelConfig& config, int threads,
                                std::vector<Phrase>& phrases) {
  const AnalysisResult a = analyze_file(path, frontend_analysis_config(config.frontend, threads));
  if (a.beats.times.size() < 2)
    throw Error(Status::bad_file, path + ": " + std::to_string(a.beats.times.size()) + " beats found; phrases need a pulse");
  MelodyConfig mc;
  mc.sample_rate = a.sample_rate;
  const MelodyExtractor melody_extractor(mc);
  const Melody melody = melody_extractor.compute(a.samples.data(), static_cast<int64_t>(a.samples.size()), threads);
  std::vector<int> beat_frames(a.beats.frames.begin(), a.beats.frames.end());
  const Segmentation seg = segment_song(to_eigen(a.mel), beat_frames, SegmentConfig{});
  PhraseInput pin;
  pin.beat_times = a.beats.times;
  for (int64_t f : a.beats.frames) pin.beat_onset.push_back(f < static_cast<int64_t>(a.onset.size()) ? a.onset[f] : 0.f);
  for (int c : seg.starts)
    pin.boundaries.push_back(c == 0 ? 0.0 : a.beats.times[std::min<size_t>(c - 1, a.beats.times.size() - 1)]);
  pin.rests = melody_rests(melody);
  pin.long_tones = melody_long_tones(melody, a.beats.times);
  pin.duration = std::max(a.duration, a.beats.times.back());
  phrases = cut_phrases(pin, PhraseConfig{});
  PhraseTensorConfig tc;
  tc.frames = config.arch.input_frames;
  tc.norm_offset = config.input.norm_offset;
  tc.norm_scale = config.input.norm_scale;
  tc.sample_rate = a.sample_rate;
  tc.hop_length = a.hop_length;
  return phrase_tensors(to_eigen(a.mel_db), phrases, tc);
}

// Runs E (no decoders, no P) and appends one JSONL line per phrase.
void embed(const Model& model, const std::string& song, const std::vector<float>& x, const std::vector<Phrase>& phrases,
           int n, int threads, std::string& jsonl) {
  RunOptions ro;
  ro.threads = threads;
  ro.logits = false;
  ro.mel = ro.melody = ro.rhythm = false;
  Outputs out;
  model.run(x.data(), n, out, ro);
  const int e = model.embed_dim();
  for (int i = 0; i < n; ++i) {
    train::PhraseRecord r;
    r.song = song;
    r.index = i;
    if (!phrases.empty()) {
      r.start = phrases[i].start;
      r.end = phrases[i].end;
    }
    r.u.assign(out.u.data.begin() + static_cast<size_t>(i) * e, out.u.data.begin() + static_cast<size_t>(i + 1) * e);
    jsonl += train::phrase_jsonl_line(r, false) + "\n";
  }
}

int run(const Options& o) {
  if (o.model.empty() || o.out_dir.empty()) throw Error(Status::bad_argument, "--model and --out are required");
  if (o.phrase_tensor.empty() == o.audio.empty())
    throw Error(Status::bad_argument, "give either audio files or --phrase-tensor X.npy");
  if (o.threads < 1) throw Error(Status::bad_argument, "--threads " + std::to_string(o.threads) + " must be >= 1");
  auto file = WeightFile::open(o.model);
  const Model model(file);
  const ModelConfig& config = file->config();
  std::error_code ec;
  std::filesystem::create_directories(o.out_dir, ec);
  if (ec) throw Error(Status::io_error, o.out_dir + ": cannot create the output folder: " + ec.message());
  std::string jsonl;
  int failed = 0;
  if (!o.phrase_tensor.empty()) {
    const NpyArray a = npy_read(o.phrase_tensor);
    if (a.shape.size() != 4 || a.shape[0] < 1 || a.shape[1] != 1 || a.shape[2] != config.arch.input_frames ||
        a.shape[3] != config.arch.input_bands)
      throw Error(Status::bad_argument, o.phrase_tensor + ": expected a [N,1," + std::to_string(config.arch.input_frames) +
                                            "," + std::to_string(config.arch.input_bands) + "] phrase tensor");
    const std::vector<float> x = a.to_float();
    const std::string song = o.song.empty() ? std::filesystem::path(o.phrase_tensor).stem().string() : o.song;
    embed(model, song, x, {}, static_cast<int>(a.shape[0]), o.threads, jsonl);
  } else {
    for (const std::string& path : o.audio) {
      try {
        std::vector<Phrase> phrases;
        const std::vector<float> x = song_phrases(path, config, o.threads, phrases);
        embed(model, song_name(path), x, phrases, static_cast<int>(phrases.size()), o.threads, jsonl);
        std::fprintf(stderr, "m2d-embed: %s: %zu phrases\n", path.c_str(), phrases.size());
      } catch (const Error& e) {
        std::fprintf(stderr, "m2d-embed: %s\n", e.what());
        ++failed;
      }
    }
  }
  if (!jsonl.empty()) write_file_atomic((std::filesystem::path(o.out_dir) / "embeddings.jsonl").string(), jsonl);
  return failed ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"m2d-embed: phrase embeddings u as JSONL for m2d-coascent (docs/training.md)"};
  app.add_option("--model", o.model, "weight file (.m2dw)");
  app.add_option("--out", o.out_dir, "output folder: embeddings.jsonl is written there");
  app.add_option("--phrase-tensor", o.phrase_tensor, "phrase tensors [N,1,T,F] (.npy) of one song instead of audio");
  app.add_option("--song", o.song, "song name for --phrase-tensor (default: the file's stem)");
  app.add_option("--threads", o.threads, "OpenMP threads")->capture_default_str();
  app.add_option("audio", o.audio, "audio files");
  tool::add_version_flag(app, "m2d-embed", {kWeightFile, kPhraseJsonl, kNpy});
  return tool::run_main("m2d-embed", app, argc, argv, [&] { return run(o); });
}
