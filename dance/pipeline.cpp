#include "dance/pipeline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "audio/analysis.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/bvh_write.h"
#include "dance/gltf_write.h"
#include "dance/render.h"
#include "dance/viewer.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "phrase/song.h"

namespace m2d {
namespace {


std::vector<float> softmax(const float* logits, int k) {
  std::vector<float> p(k);
  const float m = *std::max_element(logits, logits + k);
  double s = 0;
  for (int j = 0; j < k; ++j) s += (p[j] = std::exp(logits[j] - m));
  for (float& v : p) v = static_cast<float>(v / s);
  return p;
}

}  // namespace

AnalysisConfig frontend_analysis_config(const FrontendConfig& f, int threads) {
  AnalysisConfig a;
  a.sample_rate = f.sample_rate;
  a.mel.sample_rate = f.sample_rate;
  a.mel.n_fft = f.n_fft;
  a.mel.hop_length = f.hop_length;
  a.mel.n_mels = f.n_mels;
  a.mel.fmin = f.fmin;
  a.mel.fmax = f.fmax;
  a.mel.power = f.power;
  a.mel.center = f.center;
  a.mel.scale = f.mel_scale == "htk" ? MelScale::htk : MelScale::slaney;
  a.mel.norm = f.mel_norm == "none" ? MelNorm::none : MelNorm::slaney;
  a.db.amin = f.amin;
  a.db.top_db = f.top_db > 0 ? f.top_db : -1.f;
  a.db.ref_max = f.db_ref != "one";
  a.threads = threads;
  a.keep_samples = true;
  return a;
}

std::filesystem::path find_bundled_models(const std::filesystem::path& start) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path dir = start;
  for (int up = 0; up <= 4 && !dir.empty(); ++up, dir = dir.parent_path()) {
    for (const fs::path& candidate : {dir / "share" / "m2d" / "models", dir / "models"})
      if (fs::exists(candidate / "demo.m2dw", ec) && fs::is_directory(candidate / "demo_library", ec)) return candidate;
    if (dir == dir.parent_path()) break;
  }
  return {};
}

std::string song_name(const std::string& audio_path) { return std::filesystem::path(audio_path).stem().string(); }

std::string per_song_path(const std::string& pattern, const std::string& song, bool several) {
  if (!several) return pattern;
  const size_t at = pattern.find("{song}");
  if (at != std::string::npos) return pattern.substr(0, at) + song + pattern.substr(at + 6);
  std::filesystem::path p(pattern);
  return (p.parent_path() / (p.stem().string() + "-" + song + p.extension().string())).string();
}

std::vector<PhraseChoice> phrase_choices_capped(const Choreography& c) {
  std::vector<PhraseChoice> out = phrase_choices(c);
  double period = c.tempo > 0 ? 60.0 / c.tempo : 0.5;
  for (PhraseChoice& p : out) p.end = std::min(p.end, p.beats.back() + period);
  for (size_t i = 0; i < out.size() && i < c.phrases.size(); ++i) {
    const std::vector<int>& pos = c.phrases[i].beat_positions;
    size_t first = 0;
    while (first < pos.size() && pos[first] != 1) ++first;
    if (first > 0 && first < pos.size() && out[i].beats.size() - first >= 2) out[i].pickup = static_cast<int>(first);
  }
  return out;
}

Pipeline::Pipeline(const PipelineOptions& o) : Pipeline(o, nullptr) {}

Pipeline::Pipeline(const PipelineOptions& o, std::shared_ptr<const WeightFile> file) : options_(o) {
  if (o.threads < 1) throw Error(Status::bad_argument, "--threads must be >= 1");
  o.decode.validate();
  o.assembly.validate();
  if (!file) file = WeightFile::open(o.model_path);
  config_ = file->config();
  library_ = DanceLibrary::load(o.library_dir);
  library_.check_model(config_, o.model_path);
  const int k = config_.arch.num_classes;
  if (!o.transition_path.empty()) {
    NpyArray m = npy_read(o.transition_path);
    if (m.shape != std::vector<int64_t>{k, k})
      throw Error(Status::bad_file, o.transition_path + ": transition must be [K,K] = [" + std::to_string(k) + "," +
                                        std::to_string(k) + "]");
    transition_ = m.to_float();
    validate_transition(transition_, k, o.transition_path);
  } else if (file->has_transition()) {
    transition_ = file->read_f32("transition");
    validate_transition(transition_, k, o.model_path);
  }
  // E + P only, one resident copy of the weights (the choreography runs neither the decoders
  // nor the reference backend; docs/decisions/004-weight-footprint.md).
  LoadOptions load = LoadOptions::deploy();
  load.storage.precision = o.precision;
  model_ = std::make_shared<const Model>(file, load);
  namespace fs = std::filesystem;
  model_ref_ = {config_.model_id, fs::path(o.model_path).filename().string(), xxh64_checksum_text(file->checksum())};
  // The folder's own name: "models/demo_library/" and "." (inside it) both give "demo_library".
  fs::path lib_dir = fs::absolute(o.library_dir).lexically_normal();
  if (lib_dir.filename().empty()) lib_dir = lib_dir.parent_path();
  const std::string lib_file = lib_dir.filename().string();
  library_ref_ = {library_.name().empty() ? lib_file : library_.name(), lib_file,
                  xxh64_checksum_text(library_.index_checksum())};
}

Pipeline::~Pipeline() = default;

AnalysisConfig Pipeline::analysis_config(int threads) const { return analysis_config(threads, options_.beat_tracker); }

AnalysisConfig Pipeline::analysis_config(int threads, BeatTracker tracker) const {
  AnalysisConfig a = frontend_analysis_config(config_.frontend, threads);
  a.beat_tracker = tracker;
  return a;
}

size_t Pipeline::workspace_bytes(int max_batch) const { return model_->workspace_bytes(max_batch); }

Choreography Pipeline::choreograph(const AnalysisResult& a, const std::string& source, const ChoreographRequest& request,
                                   Workspace& ws) const {
  SongPhrases sp;
  return choreograph(a, source, request, ws, sp);
}

Choreography Pipeline::choreograph(const AnalysisResult& a, const std::string& path, const ChoreographRequest& request,
                                   Workspace& ws, SongPhrases& sp) const {
  if (request.threads < 1) throw Error(Status::bad_argument, "choreograph: threads must be >= 1");
  if (request.max_batch < 1) throw Error(Status::bad_argument, "choreograph: max_batch must be >= 1");
  request.decode.validate();
  if (a.beats.times.size() < 2)
    throw Error(Status::bad_file, path + ": " + std::to_string(a.beats.times.size()) +
                                      " beats found; a choreography needs a pulse (is it silence or too short?)");

  Profile* profile = request.profile;
  sp = analyze_phrases(a, SongConfig{}, request.threads, profile);
  const std::vector<Phrase>& phrases = sp.phrases;
  Profile::Scope tensor_stage(profile, "phrase tensors");
  PhraseTensorConfig tc;
  tc.frames = config_.arch.input_frames;
  tc.norm_offset = config_.input.norm_offset;
  tc.norm_scale = config_.input.norm_scale;
  tc.sample_rate = a.sample_rate;  // validated before song_phrase_tensors copies them itself
  tc.hop_length = a.hop_length;
  const std::vector<float> x = song_phrase_tensors(a, sp, tc);
  tensor_stage.stop();
  Profile::Scope graph_stage(profile, "graph");

  RunOptions ro;
  ro.threads = request.threads;
  ro.mel = ro.melody = ro.rhythm = false;
  const int k = config_.arch.num_classes;
  const int n = static_cast<int>(phrases.size());
  const size_t per_phrase = x.size() / std::max(n, 1);
  // Batches of max_batch keep the workspace at the size the caller preallocated; the model's
  // results don't depend on how the phrases are batched.
  // With the per-thread scratch run() adds: one allocation per workspace, not a second, larger
  // one on the first run (a caller's workspace then serves every later song as it is).
  ws.reserve(model_->workspace_bytes(std::max(1, std::min(n, request.max_batch)), request.threads));
  std::vector<std::vector<float>> probs;
  Outputs out;
  for (int first = 0; first < n; first += request.max_batch) {
    const int m = std::min(request.max_batch, n - first);
    model_->run(x.data() + first * per_phrase, m, out, ro, ws);
    for (int i = 0; i < m; ++i) probs.push_back(softmax(out.logits.data.data() + static_cast<size_t>(i) * k, k));
  }
  graph_stage.stop();
  Profile::Scope decoding_stage(profile, "decoding");
  const std::vector<DecodedPhrase> decoded = decode_sequence(probs, transition_, request.decode);

  Choreography c;
  c.source = std::filesystem::path(path).filename().string();
  c.song = song_name(path);
  c.model = model_ref_;
  c.library = library_ref_;
  c.warnings = a.native.warnings;
  c.sample_rate = a.sample_rate;
  c.duration = a.duration;
  c.tempo = a.beats.bpm;
  c.beats = a.beats.times;
  if (a.beat_tracker == BeatTracker::m2d) {
    c.beat_tracker = beat_tracker_name(a.beat_tracker);
    c.meter = a.bars.meter;
    c.meter_confidence = a.bars.confidence;
    if (a.tempo_level) {
      c.tempo_confidence = a.tempo_level->probability;
      if (a.tempo_level->alternative_bpm > 0) c.tempo_alternative = a.tempo_level->alternative_bpm;
    }
    c.downbeats = a.bars.downbeats;
  }
  c.decoding = decode_method_name(request.decode.method);
  c.lambda = request.decode.lambda;
  c.forbid_repeats = request.decode.forbid_repeats;
  for (size_t i = 0; i < phrases.size(); ++i) {
    const Phrase& ph = phrases[i];
    if (ph.end_beat <= ph.first_beat) continue;  // cut_phrases only makes these for beat-less songs
    ChoreographyPhrase q;
    q.start = ph.start;
    q.end = ph.end;
    q.beats.assign(a.beats.times.begin() + ph.first_beat, a.beats.times.begin() + ph.end_beat);
    if (!sp.beat_positions.empty()) {
      q.beat_positions.assign(sp.beat_positions.begin() + ph.first_beat, sp.beat_positions.begin() + ph.end_beat);
      q.bars = phrase_bars(sp.beat_positions, ph);
    }
    const DancePhrase& d = library_.phrase(decoded[i].dance);
    q.dance_index = decoded[i].dance;
    q.dance_id = d.id;
    q.dance_name = d.name;
    q.dance_beats = d.beats;
    q.probability = decoded[i].probability;
    for (const Alternative& alt : decoded[i].alternatives)
      q.alternatives.push_back({library_.phrase(alt.dance).id, library_.phrase(alt.dance).name, alt.probability});
    c.phrases.push_back(std::move(q));
  }
  return c;
}

SongResult Pipeline::run_song(const std::string& path, bool several, Workspace* ws, Profile* profile) const {
  const AnalysisResult a = analyze_file(path, analysis_config(options_.threads));
  add_analysis_stages(profile, a);
  return finish_song(path, a, several, ws, profile);
}

SongResult Pipeline::finish_song(const std::string& path, const AnalysisResult& a, bool several, Workspace* ws,
                                 Profile* profile) const {
  const std::string song = song_name(path);
  ChoreographRequest request;
  request.threads = options_.threads;
  request.decode = options_.decode;
  request.profile = profile;
  Workspace own_ws;
  SongPhrases sp;
  Choreography c = choreograph(a, path, request, ws ? *ws : own_ws, sp);
  Profile::Scope outputs_stage(profile, "outputs");

  SongResult r;
  std::error_code ec;
  std::filesystem::create_directories(options_.out_dir, ec);
  if (ec) throw Error(Status::io_error, options_.out_dir + ": cannot create the output folder: " + ec.message());
  const std::string base = (std::filesystem::path(options_.out_dir) / song).string();
  // A song's outputs are a set (docs/errors.md): each is rendered and written to its temporary
  // and flushed, and only when all are complete are they renamed into place; any failure (a full
  // disk, a render error) leaves no new output of this song.
  AtomicFileSet outputs;
  auto add = [&](const std::string& p, const std::string& content) {
    outputs.add(p, content);
    r.written.push_back(p);
  };
  // A version 1 library has positions only: the rigged outputs (the rotation BVH, the GLB, the
  // 3D viewer) need rotations, so that song gets the positions-only BVH and the stick-figure
  // viewer, and says so in its warnings.
  if (options_.write_motion && !library_.has_rotations())
    c.warnings.push_back(song + ": the dance library '" + library_.name() +
                         "' is format version 1 (joint positions, no rotations): wrote the positions-only " + song +
                         ".bvh and no " + song + ".glb; rebuild the library with m2d-library import for rigged outputs");
  add(base + ".json", choreography_to_json(c));
  if (options_.write_motion || !options_.html_path.empty()) {
    // A version 2 library gives skeletal motion (skeleton + root + local rotations, what the
    // rigged outputs take) and its coco13 positions; a version 1 library positions only.
    SkeletalAssembly skeletal;
    Motion motion;
    if (library_.has_rotations()) {
      skeletal = assemble_skeleton_motion(phrase_choices_capped(c), c.duration, library_, options_.assembly);
      motion = skeletal.positions;
    } else {
      motion = assemble_motion(phrase_choices_capped(c), c.duration, library_, options_.assembly);
    }
    if (options_.write_motion) {
      if (library_.has_rotations()) {
        // The rig: a 6-channel root and 3 rotation channels per joint; the same motion as a
        // skinned glTF 2.0 binary (docs/motion_outputs.md).
        add(base + ".bvh", skeleton_motion_to_bvh(skeletal.skeleton, skeletal.motion));
        add(base + ".glb", skeleton_motion_to_glb(skeletal.skeleton, skeletal.motion));
        // Every rig joint's world position (forward kinematics, metres): what an importer of the
        // BVH or the GLB must reproduce; the coco13 view stays in .joints.npy.
        const std::vector<float> world = forward_kinematics(skeletal.skeleton, skeletal.motion);
        add(base + ".rig_joints.npy",
            npy_serialize_f32(world.data(), {skeletal.motion.frames, skeletal.skeleton.joints(), 3}));
      } else {
        if (motion.joints != kCoco13Joints)
          throw Error(Status::unsupported, base + ".bvh: the positions-only BVH knows the coco13 skeleton only, library has '" +
                                               library_.skeleton() + "'");
        add(base + ".bvh", motion_to_bvh(motion, coco13_joint_names(), coco13_parents()));
      }
      add(base + ".joints.npy", npy_serialize_f32(motion.positions.data(), {motion.frames, motion.joints, 3}));
      const std::vector<float> p2 = project_2d(motion);
      add(base + ".2d.npy", npy_serialize_f32(p2.data(), {motion.frames, motion.joints, 2}));
    }
    if (!options_.html_path.empty()) {
      const std::string p = per_song_path(options_.html_path, song, several);
      ViewerInput vi;
      vi.audio_path = path;
      vi.embed_audio = options_.embed_audio;
      vi.audio_href = std::filesystem::relative(std::filesystem::absolute(path),
                                                std::filesystem::absolute(p).parent_path()).string();
      if (library_.has_rotations()) {
        ViewerScene scene;
        scene.skeleton = skeletal.skeleton;
        scene.motion = skeletal.motion;
        scene.choreography = c;
        // Every dance a phrase can be switched to in the page: the chosen ones and the alternatives.
        std::vector<char> carried(static_cast<size_t>(library_.size()), 0);
        auto carry = [&](const std::string& id) {
          const int k = library_.find(id);
          if (k < 0 || carried[static_cast<size_t>(k)]) return;
          carried[static_cast<size_t>(k)] = 1;
          const DancePhrase& d = library_.phrase(k);
          scene.clips.push_back({d.id, d.motion, d.beat_times});
        };
        for (const ChoreographyPhrase& q : c.phrases) {
          carry(q.dance_id);
          for (const ChoreographyAlternative& alt : q.alternatives) carry(alt.dance_id);
        }
        add(p, render_viewer_3d_html(scene, vi));
      } else {
        add(p, render_viewer_html(c, library_, motion, vi));
      }
    }
  }
  if (!options_.plot_path.empty()) {
    TimelineInput ti;
    const int hop = std::max(1, a.sample_rate / 100);
    ti.envelope = peak_envelope(a.samples, hop);
    ti.envelope_hop = hop / static_cast<double>(a.sample_rate);
    for (size_t i = 1; i < sp.fragments.size(); ++i) ti.fragments.push_back(sp.fragments[i].start);
    const std::string p = per_song_path(options_.plot_path, song, several);
    add(p, render_timeline_svg(c, library_, ti));
  }
  outputs.commit();
  r.choreography = std::move(c);
  return r;
}

}  // namespace m2d
