// m2d-infer: run a model.
//   m2d-infer --model FILE --input-tensor X.npy --output-dir DIR [--threads T] [--backend fast|reference|onednn]
//     X: float32 (or float64) [N, 1, input_frames, input_bands]. Writes logits.npy [N,K],
//     u.npy [N,E], ft.npy [N,E,steps], and mel.npy [N,1,128,128], melody.npy [N,1,128],
//     rhythm.npy [N,1,128] where the model has those decoders. DIR is created if missing.
//   m2d-infer [--model FILE] [--library DIR] [--out-dir DIR] [--threads N] AUDIO...
//     the main job (dance/pipeline.h): one choreography OUT_DIR/<song>.json per song, and with
//     --plot/--html/--motion its pictures and motion. Exit 1 when some songs failed. Without
//     --model/--library: the bundled demo model and library (tool::bundled_models_dir(), docs/demo.md).
//   m2d-infer ... --manifest FILE [--shard I/N | env/N] [--resume]
//     the songs of a manifest (one path per line), only shard I of N (song i when i mod N = I;
//     env: I from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID), skipping with --resume the songs
//     whose OUT_DIR/<song>.json is already a valid choreography (docs/scale.md).
//   Several songs run side by side, --threads split between them (--songs-at-once, default one
//   per thread); --profile (or M2D_PROFILE=1) prints the stage table (docs/performance.md).
// Each mode is one function; main() only parses and dispatches. Errors: "m2d-infer: <message>"
// on stderr, exit code m2d::exit_code(status).
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#if defined(__linux__)
#include <malloc.h>  // mallopt (glibc)
#endif
#include <filesystem>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/batch.h"
#include "dance/shard.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "tools/tool_main.h"

namespace {

struct TensorModeOptions {
  std::string model_path, input_path, output_dir;
  int threads = 1;
  m2d::Backend backend = m2d::Backend::fast;
  m2d::Precision precision = m2d::Precision::fp32;
};

// The outputs of one run are a set: each is written to its own temporary file, all of them are
// flushed, and only then are they renamed into place, so that a full disk leaves none of them.
void write_outputs(const std::string& dir, const m2d::Outputs& out) {
  std::vector<std::unique_ptr<m2d::AtomicFile>> files;
  for (const auto& [name, t] : m2d::named_outputs(out)) {
    if (t->shape.empty()) continue;
    files.push_back(std::make_unique<m2d::AtomicFile>((std::filesystem::path(dir) / (std::string(name) + ".npy")).string()));
    files.back()->write(m2d::npy_serialize_f32(t->data.data(), t->shape));
  }
  for (auto& f : files) f->flush();
  for (auto& f : files) f->commit();
}

int run_tensor_mode(const TensorModeOptions& o) {
  // Every network (the outputs are written where the model has them), the fast backend's
  // weights only: one resident copy (docs/decisions/004-weight-footprint.md).
  m2d::LoadOptions load;
  load.storage.reference = o.backend != m2d::Backend::fast;  // reference and onednn read the fp32 weights
  load.storage.precision = o.precision;
  const m2d::Model model(m2d::WeightFile::open(o.model_path), load);
  const m2d::ArchConfig& arch = model.arch();
  const m2d::NpyArray x = m2d::npy_read(o.input_path);
  const std::vector<float> src = m2d::encoder_input(x, arch, o.input_path);
  const int n = int(x.shape[0]);

  m2d::RunOptions options;
  options.threads = o.threads;
  options.backend = o.backend;
  m2d::Workspace ws(model.workspace_bytes(n));
  m2d::Outputs out;
  model.run(src.data(), n, out, options, ws);

  std::error_code ec;
  std::filesystem::create_directories(o.output_dir, ec);
  if (ec) throw m2d::Error(m2d::Status::io_error, o.output_dir + ": cannot create the output folder: " + ec.message());
  write_outputs(o.output_dir, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
#if defined(__GLIBC__)
  // Footprint (docs/decisions/004-weight-footprint.md): glibc raises its mmap threshold to the size of every
  // large buffer freed (up to 32 MiB), after which a song's analysis buffers come from the heap
  // and stay resident once freed. A fixed 1 MiB threshold hands them back: fp16 paper model,
  // 3-minute song: 141,180 -> 122,224 KiB peak RSS. A process-wide policy, so the tool sets it, not the library.
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
#endif
  CLI::App app{"m2d-infer: run an m2d model"};
  TensorModeOptions tensor;
  app.add_option("--model", tensor.model_path, "weight file (.m2dw); audio mode default: the bundled demo.m2dw");
  app.add_option("--input-tensor", tensor.input_path, "[N,1,128,128] float32 .npy: run the graph on it");
  app.add_option("--output-dir", tensor.output_dir, "folder for the output .npy files");
  app.add_option("--threads", tensor.threads, "threads (>= 1); results do not depend on it")
      ->check(CLI::Range(1, 1024));
  std::string backend_text = "fast";
  app.add_option("--backend", backend_text, "--input-tensor mode: fast | reference | onednn (builds with -DM2D_WITH_ONEDNN=ON)")
      ->capture_default_str();
  std::string precision_text = "fp32";
  app.add_option("--precision", precision_text,
                 "fp32 | bf16 | int8: E and P's arithmetic (docs/precision.md); bf16 needs AVX-512 BF16, int8 AVX-512 VNNI and a "
                 "file from m2d-convert quantize, else fp32 runs")
      ->capture_default_str();
  // Audio mode (dance/batch.h); --model and --threads are shared with the tensor mode.
  m2d::PipelineOptions audio;
  std::vector<std::string> audio_files;
  std::string decode_method = "viterbi";
  audio.out_dir = ".";
  app.add_option("audio", audio_files, "audio files: the main job, one choreography per song");
  std::string manifest, shard_text;
  bool resume = false;
  app.add_option("--manifest", manifest, "file of audio paths, one per line (relative to the manifest's folder)");
  app.add_option("--shard", shard_text, "I/N: only songs i with i mod N = I (0-based); env/N: I from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID");
  app.add_flag("--resume", resume, "skip songs whose <song>.json in --out-dir is already a valid choreography");
  app.add_option("--library", audio.library_dir, "dance library folder (default: the bundled demo_library)");
  app.add_option("--out-dir", audio.out_dir, "folder for <song>.json (and --motion files)")->capture_default_str();
  app.add_option("--transition", audio.transition_path, "[K,K] .npy transition matrix M (default: the model's, else uniform)");
  app.add_option("--decode", decode_method, "viterbi | greedy")->capture_default_str();
  app.add_option("--lambda", audio.decode.lambda, "weight of log M in the Viterbi score")->capture_default_str();
  app.add_option("--top-k", audio.decode.top_k, "alternatives listed per phrase")->capture_default_str();
  app.add_flag("--no-repeat", audio.decode.forbid_repeats, "never the same dance phrase twice in a row");
  m2d::BatchOptions batch;
  bool profile = m2d::profile_requested_by_env();
  app.add_option("--songs-at-once", batch.songs_at_once,
                 "songs in flight side by side, --threads split between them (0: one per thread)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  app.add_flag("--profile", profile, "print each stage's wall and CPU time on stderr (also M2D_PROFILE=1)");
  std::string beats_text = "m2d";
  app.add_option("--beats", beats_text, "beat tracker: m2d (downbeats, meter, phrases in bars) or librosa (earlier versions' beats and phrases)")
      ->capture_default_str();
  app.add_option("--plot", audio.plot_path, "SVG timeline (several songs: {song} in the name, or -<song> is added)");
  app.add_option("--html", audio.html_path, "HTML viewer with the song and a dancing stick figure (naming as --plot)");
  app.add_flag("--motion", audio.write_motion, "also write <song>.bvh (rotations), <song>.glb (skinned glTF 2.0), <song>.rig_joints.npy, <song>.joints.npy, <song>.2d.npy");
  app.add_flag("--in-place", audio.assembly.in_place, "skeletal motion: remove the root's floor-plane travel (default: root motion kept)");
  app.add_flag("!--embed-audio", audio.embed_audio, "the viewer references the audio file instead of embedding it");
  m2d::tool::add_version_flag(app, "m2d-infer", {m2d::kWeightFile, m2d::kDanceLibrary, m2d::kChoreography, m2d::kNpy});
  return m2d::tool::run_main("m2d-infer", app, argc, argv, [&] {
    tensor.backend = m2d::parse_backend(backend_text);
    tensor.precision = m2d::parse_precision(precision_text);
    if (!m2d::precision_runs(tensor.precision))
      std::fprintf(stderr, "m2d-infer: %s\n", m2d::precision_fallback_message(tensor.precision).c_str());
    if (tensor.precision != m2d::Precision::fp32 && tensor.backend != m2d::Backend::fast)
      throw m2d::Error(m2d::Status::bad_argument, "--precision " + precision_text + " runs on the fast backend only");
    audio.beat_tracker = m2d::parse_beat_tracker(beats_text);
    if (!manifest.empty()) {
      const std::vector<std::string> listed = m2d::read_manifest(manifest);
      audio_files.insert(audio_files.end(), listed.begin(), listed.end());
    }
    if (!shard_text.empty()) {
      if (manifest.empty()) throw m2d::Error(m2d::Status::bad_argument, "--shard needs --manifest FILE");
      audio_files = m2d::shard_songs(audio_files, m2d::parse_shard(shard_text));
    }
    if (resume) {
      std::vector<std::string> todo;
      for (const std::string& a : audio_files)
        if (!m2d::choreography_done((std::filesystem::path(audio.out_dir) / (m2d::song_name(a) + ".json")).string()))
          todo.push_back(a);
      std::fprintf(stderr, "m2d-infer: --resume: %zu of %zu songs already done\n", audio_files.size() - todo.size(),
                   audio_files.size());
      if (todo.empty() && !audio_files.empty()) return 0;
      audio_files = todo;
    }
    if (!shard_text.empty() && audio_files.empty()) {
      std::fprintf(stderr, "m2d-infer: shard %s has no songs\n", shard_text.c_str());
      return 0;
    }
    if (!audio_files.empty()) {
      if (!tensor.input_path.empty()) throw m2d::Error(m2d::Status::bad_argument, "give audio files or --input-tensor, not both");
      if (tensor.backend != m2d::Backend::fast)
        throw m2d::Error(m2d::Status::bad_argument, "--backend: the audio mode runs the fast backend; --backend is for --input-tensor");
      if (tensor.model_path.empty() || audio.library_dir.empty()) {
        const std::filesystem::path models = m2d::tool::bundled_models_dir(argv[0]);
        if (tensor.model_path.empty()) tensor.model_path = (models / "demo.m2dw").string();
        if (audio.library_dir.empty()) audio.library_dir = (models / "demo_library").string();
      }
      audio.model_path = tensor.model_path;
      audio.threads = tensor.threads;
      audio.precision = tensor.precision;
      audio.decode.method = m2d::parse_decode_method(decode_method);
      m2d::Profile stages;
      if (profile) batch.profile = &stages;
      std::shared_ptr<const void> loaded;
      batch.keep_loaded = &loaded;
      const double t0 = m2d::wall_seconds();
      const int rc = m2d::run_batch(audio, audio_files, stderr, batch).exit_code();
      if (profile)
        std::fprintf(stderr, "m2d-infer: profile of %zu song%s, %d at once, --threads %d\n%s", audio_files.size(),
                     audio_files.size() == 1 ? "" : "s",
                     m2d::batch_songs_at_once(batch.songs_at_once, audio.threads, audio_files.size()), audio.threads,
                     stages.table(m2d::wall_seconds() - t0).c_str());
      return m2d::tool::exit_leaving(rc, loaded);
    }
    if (tensor.input_path.empty())
      throw m2d::Error(m2d::Status::bad_argument, "nothing to do: give audio files, or --input-tensor X.npy --output-dir DIR");
    if (tensor.model_path.empty())
      throw m2d::Error(m2d::Status::bad_argument, "--input-tensor needs --model FILE");
    if (tensor.output_dir.empty())
      throw m2d::Error(m2d::Status::bad_argument, "--input-tensor needs --output-dir DIR");
    return run_tensor_mode(tensor);
  });
}
