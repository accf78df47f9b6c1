// m2d-eval: dance-beat evaluation (SPEC §7) of a motion against its song's beats.
//   m2d-eval --motion FILE.npy [--fps 30] (--audio FILE | --beats FILE.json)
//     a motion [frames, joints, 2 or 3] (3D is projected frontally) against the beats of the
//     audio (m2d's front end) or of a JSON file (a choreography, an m2d-analyze output or a bare
//     array of seconds).
//   m2d-eval --choreography FILE.json [--library DIR] [--random-trials N] [--seed S]
//     the motion the choreography implies (its clips time-warped onto its beats) against the
//     song's beats stored in the choreography, plus two baselines: random dance phrases (same
//     music phrases, dances drawn uniformly, time-warped; mean over N draws) and the chosen
//     phrases without time-warping (each clip at its own speed from its phrase's start).
// Prints one JSON object: beat_coverage, beat_hit_rate, beat_align_score, dance_beats,
// music_beats, dance_beat_times (s) (and "baselines" with the same fields but the times in
// choreography mode). With a version 2
// library, choreography mode adds "motion" (docs/motion_metrics.md): at every clip boundary the
// root jump (m/s), the joints' velocity jump (m/s per frame) and the turn rate (deg/s), the same
// measures inside the clips the choreography uses and inside the assembly away from boundaries,
// the same boundaries without root alignment, and foot skate of the assembly and of the clips.
// Errors: "m2d-eval: <message>" on stderr, exit code m2d::exit_code(status).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <new>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/beat_detect.h"
#include "dance/choreography.h"
#include "dance/library.h"
#include "dance/motion.h"
#include "dance/motion_metrics.h"
#include "dance/pipeline.h"
#include "tools/tool_main.h"

namespace {

using ojson = nlohmann::ordered_json;

struct EvalOptions {
  std::string motion_path, audio_path, beats_path, choreography_path, library_dir;
  float fps = 30;             // of --motion
  float eval_fps = 60;        // assembly rate in choreography mode (NOTES: detect at 60 fps)
  bool in_place = false;
  m2d::AssemblyOptions assembly;  // crossfade of choreography mode (m2d-infer's defaults)
  double tolerance = 0.1, sigma = 0.05;
  int random_trials = 10;
  unsigned seed = 1;
  m2d::DanceBeatConfig detector;
  const char* argv0 = "";
};

// The library a choreography names by file name and checksum (docs/choreography.md): the folder
// of that name beside the choreography, else the bundled one, whichever has the same library.json.
std::string find_library(const m2d::Choreography& c, const EvalOptions& o) {
  namespace fs = std::filesystem;
  const fs::path beside = fs::path(o.choreography_path).parent_path() / c.library.file;
  const fs::path bundled = m2d::tool::bundled_models_dir(o.argv0) / c.library.file;
  std::error_code ec;
  for (const fs::path& dir : {beside, bundled}) {
    if (c.library.file.empty() || !fs::exists(dir / "library.json", ec)) continue;
    if (c.library.checksum.empty() || m2d::xxh64_checksum_text(m2d::DanceLibrary::load(dir.string()).index_checksum()) == c.library.checksum)
      return dir.string();
  }
  throw m2d::Error(m2d::Status::bad_argument, o.choreography_path + ": names dance library '" + c.library.file + "' (" +
                                                  c.library.checksum + "), which is neither beside it nor the bundled one; give --library DIR");
}

std::string file_name(const std::string& path) { return std::filesystem::path(path).filename().string(); }

ojson metrics_json(const m2d::BeatMetrics& m) {
  ojson j;
  j["beat_coverage"] = m.beat_coverage;
  j["beat_hit_rate"] = m.beat_hit_rate;
  j["beat_align_score"] = m.beat_align_score;
  j["dance_beats"] = m.dance_beats;
  j["music_beats"] = m.music_beats;
  return j;
}

std::vector<double> read_beats(const std::string& path) {
  ojson j;
  try {
    j = ojson::parse(m2d::read_file(path));
  } catch (const ojson::exception& e) {
    throw m2d::Error(m2d::Status::bad_file, path + ": not valid JSON: " + e.what());
  }
  const ojson* arr = &j;
  if (j.is_object()) {
    for (const char* key : {"beats", "beat_times"})
      if (j.contains(key)) arr = &j[key];
  }
  if (!arr->is_array()) throw m2d::Error(m2d::Status::bad_file, path + ": no beat times (an array, or an object with 'beats')");
  std::vector<double> out;
  for (const ojson& v : *arr) {
    if (!v.is_number()) throw m2d::Error(m2d::Status::bad_file, path + ": beat times must be numbers (seconds)");
    out.push_back(v.get<double>());
  }
  return out;
}

m2d::BeatMetrics evaluate(const m2d::Motion& m, const std::vector<double>& music, const EvalOptions& o,
                         std::vector<double>* dance_beats = nullptr) {
  const std::vector<float> s = m2d::project_2d(m);
  std::vector<double> beats = m2d::detect_dance_beats(s.data(), m.frames, m.joints, m.fps, o.detector);
  const m2d::BeatMetrics out = m2d::beat_metrics(beats, music, o.tolerance, o.sigma);
  if (dance_beats) *dance_beats = std::move(beats);
  return out;
}

int run_motion_mode(const EvalOptions& o) {
  int frames = 0, joints = 0;
  const std::vector<float> s = m2d::read_motion_2d(o.motion_path, &frames, &joints);
  std::vector<double> music;
  if (!o.beats_path.empty()) {
    music = read_beats(o.beats_path);
  } else {
    m2d::AnalysisConfig ac;
    ac.keep_samples = false;
    music = m2d::analyze_file(o.audio_path, ac).beats.times;
  }
  const auto beats = m2d::detect_dance_beats(s.data(), frames, joints, o.fps, o.detector);
  ojson j;
  // File names only: the report carries no path of the machine that made it.
  j["motion"] = file_name(o.motion_path);
  j["music"] = file_name(o.beats_path.empty() ? o.audio_path : o.beats_path);
  const ojson metrics = metrics_json(m2d::beat_metrics(beats, music, o.tolerance, o.sigma));
  for (auto& [k, v] : metrics.items()) j[k] = v;
  j["dance_beat_times"] = beats;
  std::printf("%s\n", j.dump(1).c_str());
  return 0;
}

ojson spread_json(const m2d::Spread& s) { return {{"count", s.count}, {"p50", s.p50}, {"p99", s.p99}, {"max", s.max}}; }

ojson skate_json(const m2d::FootSkate& s) {
  return {{"contact_share", s.contact_share}, {"mean_contact_speed", s.mean_speed}, {"skating_share", s.skating_share},
          {"contact_frames", s.contact_frames}};
}

// The largest value of per-frame measure `v` (v[i] belongs to frame i + first) in the frames
// next to time t.
double near(const std::vector<double>& v, int first, double t, float fps) {
  const int fb = static_cast<int>(std::lround(t * fps));
  double best = 0;
  for (int f = fb - 1; f <= fb + 1; ++f) {
    const int i = f - first;
    if (i >= 0 && i < static_cast<int>(v.size())) best = std::max(best, v[i]);
  }
  return best;
}

// A boundary's value: the largest in the frames next to the hand-over and next to the middle of
// its crossfade, where the blend weight changes fastest (the crossfade ends at the hand-over).
double at_boundary(const std::vector<double>& v, double t, double middle, float fps) {
  return std::max(near(v, 1, t, fps), near(v, 1, middle, fps));
}

struct Continuity {
  std::vector<double> root, velocity, turn;  // per frame; root/turn from frame 1, velocity from frame 1
};

Continuity continuity(const m2d::Skeleton& sk, const std::vector<int>& coco, const m2d::SkeletonMotion& m) {
  const std::vector<float> fk = m2d::forward_kinematics(sk, m);
  return {m2d::root_speeds(m), m2d::velocity_jumps(fk, m.frames, sk.joints(), m.fps),
          m2d::turn_rates(fk, m.frames, sk.joints(), coco[7], coco[8], m.fps)};
}

ojson boundary_json(const Continuity& c, const m2d::SkeletalAssembly& sa, ojson* list) {
  const float fps = sa.motion.fps;
  std::vector<double> root, vel, turn;
  for (size_t b = 0; b < sa.boundaries.size(); ++b) {
    const double t = sa.boundaries[b], middle = sa.crossfade_middles[b];
    root.push_back(at_boundary(c.root, t, middle, fps));
    vel.push_back(at_boundary(c.velocity, t, middle, fps));
    turn.push_back(at_boundary(c.turn, t, middle, fps));
    if (list) list->push_back({{"time", t}, {"root_jump", root.back()}, {"velocity_jump", vel.back()}, {"turn_rate", turn.back()}});
  }
  return {{"root_jump", spread_json(m2d::spread(root))}, {"velocity_jump", spread_json(m2d::spread(vel))},
          {"turn_rate", spread_json(m2d::spread(turn))}};
}

// Root jump, velocity jump, turn rate at the boundaries and inside the clips; foot skate.
ojson motion_quality(const m2d::DanceLibrary& lib, const std::vector<m2d::PhraseChoice>& chosen, double duration,
                     const m2d::SkeletalAssembly& sa, const m2d::AssemblyOptions& ao) {
  const m2d::Skeleton& sk = lib.rig();
  const std::vector<int>& coco = lib.coco13_joints();
  const float fps = sa.motion.fps;
  ojson j;
  j["boundaries"] = static_cast<int>(sa.boundaries.size());
  ojson list = ojson::array();
  const Continuity c = continuity(sk, coco, sa.motion);
  j["at_boundaries"] = boundary_json(c, sa, &list);
  // Away from boundaries: frames farther than the crossfade plus two frames from every one.
  Continuity away;
  const double guard = std::max(ao.blend_after, 1 - ao.blend_after) * ao.blend_seconds + 2.0 / fps;
  for (size_t i = 0; i < c.root.size(); ++i) {
    const double t = (i + 1) / static_cast<double>(fps);
    bool far = true;
    for (double b : sa.boundaries) far = far && std::fabs(t - b) > guard;
    if (!far) continue;
    away.root.push_back(c.root[i]);
    away.turn.push_back(c.turn[i]);
    if (i < c.velocity.size()) away.velocity.push_back(c.velocity[i]);
  }
  j["inside_assembly"] = {{"root_jump", spread_json(m2d::spread(away.root))},
                          {"velocity_jump", spread_json(m2d::spread(away.velocity))},
                          {"turn_rate", spread_json(m2d::spread(away.turn))}};
  // The clips the choreography uses, as stored.
  std::vector<int> used;
  for (const m2d::PhraseChoice& p : chosen)
    if (std::find(used.begin(), used.end(), p.dance) == used.end()) used.push_back(p.dance);
  Continuity clips;
  std::vector<m2d::FootSkate> clip_skate;
  for (int d : used) {
    const m2d::SkeletonMotion& m = lib.phrase(d).motion;
    const Continuity k = continuity(sk, coco, m);
    clips.root.insert(clips.root.end(), k.root.begin(), k.root.end());
    clips.velocity.insert(clips.velocity.end(), k.velocity.begin(), k.velocity.end());
    clips.turn.insert(clips.turn.end(), k.turn.begin(), k.turn.end());
    clip_skate.push_back(m2d::foot_skate(sk, coco, m2d::forward_kinematics(sk, m), m.frames, m.fps));
  }
  const m2d::Spread clip_root = m2d::spread(clips.root);
  j["inside_clips"] = {{"clips", static_cast<int>(used.size())},
                       {"root_jump", spread_json(clip_root)},
                       {"velocity_jump", spread_json(m2d::spread(clips.velocity))},
                       {"turn_rate", spread_json(m2d::spread(clips.turn))}};
  j["boundary_root_jump_within_clip_p99"] = j["at_boundaries"]["root_jump"]["max"].get<double>() <= clip_root.p99;
  // The same boundaries without root alignment: what the alignment removes.
  m2d::AssemblyOptions raw = ao;
  raw.align_roots = false;
  const m2d::SkeletalAssembly unaligned = m2d::assemble_skeleton_motion(chosen, duration, lib, raw);
  j["unaligned_at_boundaries"] = boundary_json(continuity(sk, coco, unaligned.motion), unaligned, nullptr);
  j["foot_skate"] = {{"assembly", skate_json(m2d::foot_skate(sk, coco, m2d::forward_kinematics(sk, sa.motion),
                                                             sa.motion.frames, fps))},
                     {"clips", skate_json(m2d::combine(clip_skate))}};
  j["per_boundary"] = list;
  return j;
}

int run_choreography_mode(const EvalOptions& o) {
  const m2d::Choreography c = m2d::read_choreography(o.choreography_path);
  const m2d::DanceLibrary lib = m2d::DanceLibrary::load(o.library_dir.empty() ? find_library(c, o) : o.library_dir);
  if (c.phrases.empty()) throw m2d::Error(m2d::Status::bad_file, o.choreography_path + ": no phrases to evaluate");
  m2d::AssemblyOptions ao = o.assembly;
  ao.fps = o.eval_fps;
  ao.in_place = o.in_place;
  std::vector<m2d::PhraseChoice> chosen = m2d::phrase_choices_capped(c);
  for (size_t i = 0; i < chosen.size(); ++i) {
    const int idx = lib.find(c.phrases[i].dance_id);
    if (idx < 0)
      throw m2d::Error(m2d::Status::bad_file, o.choreography_path + ": phrases[" + std::to_string(i) + "] names dance '" +
                                                  c.phrases[i].dance_id + "', which library '" + lib.dir() + "' lacks");
    chosen[i].dance = idx;  // by id: an edited choreography may have changed the id only
  }
  ojson quality;
  m2d::BeatMetrics m2d_metrics;
  std::vector<double> dance_beats;
  if (lib.has_rotations()) {
    const m2d::SkeletalAssembly sa = m2d::assemble_skeleton_motion(chosen, c.duration, lib, ao);
    m2d_metrics = evaluate(sa.positions, c.beats, o, &dance_beats);
    quality = motion_quality(lib, chosen, c.duration, sa, ao);
  } else {
    m2d_metrics = evaluate(m2d::assemble_motion(chosen, c.duration, lib, ao), c.beats, o, &dance_beats);
  }

  std::mt19937 rng(o.seed);
  std::uniform_int_distribution<int> pick(0, lib.size() - 1);
  m2d::BeatMetrics random;
  for (int t = 0; t < o.random_trials; ++t) {
    std::vector<m2d::PhraseChoice> r = chosen;
    for (auto& p : r) p.dance = pick(rng);
    const m2d::BeatMetrics m = evaluate(m2d::assemble_motion(r, c.duration, lib, ao), c.beats, o);
    random.beat_coverage += m.beat_coverage / o.random_trials;
    random.beat_hit_rate += m.beat_hit_rate / o.random_trials;
    random.beat_align_score += m.beat_align_score / o.random_trials;
    random.dance_beats += m.dance_beats;
    random.music_beats = m.music_beats;
  }
  random.dance_beats = (random.dance_beats + o.random_trials / 2) / o.random_trials;
  ao.time_warp = false;
  const m2d::BeatMetrics no_warp = evaluate(m2d::assemble_motion(chosen, c.duration, lib, ao), c.beats, o);

  ojson j;
  j["choreography"] = file_name(o.choreography_path);
  j["song"] = c.song;
  const ojson metrics = metrics_json(m2d_metrics);
  for (auto& [k, v] : metrics.items()) j[k] = v;
  j["baselines"]["random"] = metrics_json(random);
  j["baselines"]["random"]["trials"] = o.random_trials;
  j["baselines"]["no_warp"] = metrics_json(no_warp);
  if (!quality.is_null()) j["motion"] = quality;
  j["dance_beat_times"] = dance_beats;
  std::printf("%s\n", j.dump(1).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"m2d-eval: dance-beat evaluation of a motion against the music's beats (SPEC §7)"};
  EvalOptions o;
  app.add_option("--motion", o.motion_path, "[frames, joints, 2|3] .npy motion");
  app.add_option("--fps", o.fps, "frame rate of --motion")->capture_default_str()->check(CLI::Range(1.0, 1000.0));
  app.add_option("--audio", o.audio_path, "the song (beats by m2d's front end)");
  app.add_option("--beats", o.beats_path, "JSON beat times instead of --audio");
  app.add_option("--choreography", o.choreography_path, "a choreography from m2d-infer");
  app.add_option("--library", o.library_dir, "dance library (default: the one the choreography names, found beside it or bundled)");
  o.argv0 = argv[0];
  app.add_option("--eval-fps", o.eval_fps, "assembly frame rate in choreography mode")->capture_default_str();
  app.add_option("--blend", o.assembly.blend_seconds, "crossfade length at clip boundaries, s")->capture_default_str();
  app.add_option("--blend-after", o.assembly.blend_after, "share of the crossfade after the boundary (0: ends there, 0.5: centred)")
      ->capture_default_str();
  app.add_flag("--fixed-blend", [&](int64_t) { o.assembly.blend_fit = o.assembly.blend_by_beats = false; },
               "every crossfade --blend long (default: each boundary's is chosen by the music beats and the root step)");
  app.add_flag("--no-beat-blend", [&](int64_t) { o.assembly.blend_by_beats = false; },
               "choose the crossfade by the root step alone (a boundary whose step would exceed the clips' p99 takes 0.8 or 0.6 x --blend)");
  app.add_flag("--in-place", o.in_place, "assemble with the root's floor-plane travel removed (m2d-infer --in-place)");
  app.add_option("--random-trials", o.random_trials, "draws of the random baseline")->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--seed", o.seed, "seed of the random baseline")->capture_default_str();
  app.add_option("--tolerance", o.tolerance, "hit window, s")->capture_default_str();
  app.add_option("--sigma", o.sigma, "beat-align sigma, s")->capture_default_str();
  app.add_option("--alpha-v", o.detector.alpha_v, "velocity threshold factor")->capture_default_str();
  app.add_option("--alpha-a", o.detector.alpha_a, "acceleration threshold factor")->capture_default_str();
  app.add_option("--window", o.detector.window_seconds, "non-maximum suppression window, s")->capture_default_str();
  app.add_option("--smooth", o.detector.smooth_seconds, "Gaussian smoothing sigma of the positions, s")->capture_default_str();
  m2d::tool::add_version_flag(app, "m2d-eval", {m2d::kChoreography, m2d::kDanceLibrary, m2d::kNpy});
  return m2d::tool::run_main("m2d-eval", app, argc, argv, [&] {
    if (!o.choreography_path.empty()) {
      if (!o.motion_path.empty()) throw m2d::Error(m2d::Status::bad_argument, "give --choreography or --motion, not both");
      return run_choreography_mode(o);
    }
    if (o.motion_path.empty()) throw m2d::Error(m2d::Status::bad_argument, "nothing to do: give --choreography FILE, or --motion FILE with --audio or --beats");
    if (o.audio_path.empty() == o.beats_path.empty())
      throw m2d::Error(m2d::Status::bad_argument, "--motion needs exactly one of --audio FILE, --beats FILE");
    return run_motion_mode(o);
  });
}
