// m2d-library: build and inspect dance libraries (docs/dance_library.md).
//   m2d-library import LIBRARY TAKE.bvh[.gz]... --style S [--id ID] [--name N] [--beats FILE]
//       [--bvh-scale M] [--source-fps F] [--skip N] [--trim S] [--map FILE] [--fps 30]
//       [--phrase-beats 8] [--library-name N] [--skeleton-name N] [--drop-joint J]... [--height M]
//     adds the takes' phrases to LIBRARY (a version 2 library; created from the first take's
//     skeleton when missing). Beats: the SPEC §7 detector, or --beats (a JSON array of seconds
//     from the first frame kept). Nothing is changed on failure.
//   m2d-library check LIBRARY [--model FILE]
//     loads and validates everything (and the model's K and dance ids); prints a report.
//   m2d-library info LIBRARY
//     prints the library's name, version, skeleton and phrases as JSON.
// Errors: "m2d-library: <message>" on stderr, exit code m2d::exit_code(status).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <new>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/library.h"
#include "dance/library_build.h"
#include "dance/motion_metrics.h"
#include "dance/skeleton_ops.h"
#include "nets/weight_file.h"
#include "tools/tool_main.h"

namespace {

using ojson = nlohmann::ordered_json;

struct ImportArgs {
  std::string library;
  std::vector<std::string> bvh;
  std::string beats_path, map_path;
  m2d::TakeImport take;
  m2d::LibraryImportOptions options;
  bool float32 = false;
};

int run_import(ImportArgs a) {
  if (!a.beats_path.empty() && a.bvh.size() != 1)
    throw m2d::Error(m2d::Status::bad_argument, "--beats belongs to one take: import one BVH file with it");
  if (!a.take.id.empty() && a.bvh.size() != 1)
    throw m2d::Error(m2d::Status::bad_argument, "--id names one take: import one BVH file with it");
  if (!a.beats_path.empty()) {
    a.take.beats = m2d::read_beat_file(a.beats_path);
    a.take.have_beats = true;
  }
  if (!a.map_path.empty()) {
    ojson j;
    try {
      j = ojson::parse(m2d::read_file(a.map_path));
    } catch (const ojson::exception& e) {
      throw m2d::Error(m2d::Status::bad_file, a.map_path + ": not valid JSON: " + e.what());
    }
    if (!j.is_object()) throw m2d::Error(m2d::Status::bad_file, a.map_path + ": a joint map is an object {library joint: take joint}");
    for (auto& [k, v] : j.items()) {
      if (!v.is_string()) throw m2d::Error(m2d::Status::bad_file, a.map_path + ": '" + k + "' must map to a joint name or \"\"");
      a.take.joint_map.emplace_back(k, v.get<std::string>());
    }
  }
  a.options.float16 = !a.float32;
  std::vector<m2d::TakeImport> takes;
  for (const std::string& f : a.bvh) {
    m2d::TakeImport t = a.take;
    t.bvh_path = f;
    takes.push_back(t);
  }
  const auto reports = m2d::import_takes(a.library, takes, a.options);
  for (const auto& r : reports)
    std::printf("%s: %.1f s, %d beats (median interval %.3f s), %d phrases\n", r.id.c_str(), r.seconds, r.beats,
                r.median_interval, r.phrases);
  const m2d::DanceLibrary lib = m2d::DanceLibrary::load(a.library);
  std::printf("m2d-library: %d phrases in %s\n", lib.size(), a.library.c_str());
  return 0;
}

int run_check(const std::string& dir, const std::string& model_path) {
  const m2d::DanceLibrary lib = m2d::DanceLibrary::load(dir);  // every format rule
  if (!model_path.empty()) lib.check_model(m2d::WeightFile::open(model_path)->config(), model_path);
  ojson j;
  j["library"] = dir;
  j["version"] = lib.version();
  j["phrases"] = lib.size();
  int frames = 0;
  std::vector<double> root_speed;  // m/s, frame to frame, inside the clips
  for (const m2d::DancePhrase& p : lib.phrases()) {
    frames += p.data.frames;
    if (!lib.has_rotations()) continue;
    const std::vector<float> fk = m2d::forward_kinematics(lib.rig(), p.motion);
    for (float v : fk)
      if (!std::isfinite(v)) throw m2d::Error(m2d::Status::bad_file, dir + ": phrase '" + p.id + "': forward kinematics is not finite");
    const std::vector<double> v = m2d::root_speeds(p.motion);
    root_speed.insert(root_speed.end(), v.begin(), v.end());
  }
  j["frames"] = frames;
  if (lib.has_rotations()) {
    j["joints"] = lib.rig().joints();
    const m2d::Spread sp = m2d::spread(root_speed);
    j["root_speed_m_per_s"] = {{"p50", sp.p50}, {"p99", sp.p99}, {"max", sp.max}};
  }
  if (!model_path.empty()) j["model"] = model_path + ": K and dance ids match";
  j["ok"] = true;
  std::printf("%s\n", j.dump(1).c_str());
  return 0;
}

int run_info(const std::string& dir) {
  const m2d::DanceLibrary lib = m2d::DanceLibrary::load(dir);
  ojson j;
  j["library"] = dir;
  j["name"] = lib.name();
  j["version"] = lib.version();
  j["skeleton"] = lib.skeleton();
  j["rotations"] = lib.has_rotations();
  if (lib.has_rotations()) {
    j["joints"] = lib.rig().names;
    ojson map = ojson::object();
    for (size_t k = 0; k < lib.coco13_joints().size(); ++k)
      map[m2d::coco13_joint_names()[k]] = lib.rig().names[lib.coco13_joints()[k]];
    j["coco13"] = map;
    j["body_height_m"] = m2d::rest_body_height(lib.rig(), lib.coco13_joints());
  } else {
    j["joints"] = lib.joint_names();
  }
  std::map<std::string, int> styles;
  double seconds = 0;
  for (const m2d::DancePhrase& p : lib.phrases()) {
    ++styles[p.style];
    seconds += p.duration();
  }
  j["phrases"] = lib.size();
  j["styles"] = styles;
  j["seconds"] = std::round(seconds * 10) / 10;
  ojson list = ojson::array();
  for (const m2d::DancePhrase& p : lib.phrases())
    list.push_back({{"id", p.id}, {"style", p.style}, {"beats", p.beats}, {"frames", p.data.frames}, {"frame_rate", p.frame_rate}});
  j["list"] = list;
  std::printf("%s\n", j.dump(1).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"m2d-library: build and inspect dance libraries (docs/dance_library.md)"};
  app.require_subcommand(1);
  ImportArgs ia;
  CLI::App* imp = app.add_subcommand("import", "add BVH takes to a library (created when missing)");
  imp->add_option("library", ia.library, "library folder")->required();
  imp->add_option("bvh", ia.bvh, "BVH takes (.bvh or .bvh.gz)")->required();
  imp->add_option("--style", ia.take.style, "dance style of the takes (salsa, modern, ...)")->required();
  imp->add_option("--id", ia.take.id, "take id; phrase ids are <id>-NN (default: the file's stem)");
  imp->add_option("--name", ia.take.name, "take name for people; phrases are '<name> #n'");
  imp->add_option("--license", ia.take.license, "licence of the take's data")->capture_default_str();
  imp->add_option("--source", ia.take.source, "where the take came from (default: the file name)");
  imp->add_option("--beats", ia.beats_path, "JSON beat times (s from the first frame kept) instead of the detector");
  imp->add_option("--bvh-scale", ia.take.bvh_scale, "metres per BVH unit (CMU: 0.0254/0.45)")->capture_default_str()
      ->check(CLI::PositiveNumber);
  imp->add_option("--source-fps", ia.take.source_fps, "the take's real frame rate when its Frame Time is wrong");
  imp->add_option("--skip", ia.take.skip_frames, "frames dropped at the start")->capture_default_str()->check(CLI::NonNegativeNumber);
  imp->add_option("--trim", ia.take.trim_seconds, "seconds dropped at each end")->capture_default_str()->check(CLI::NonNegativeNumber);
  imp->add_option("--map", ia.map_path, "JSON {library joint: take joint} where names differ (\"\": follows nothing)");
  imp->add_option("--fps", ia.options.fps, "clip frame rate")->capture_default_str();
  imp->add_option("--phrase-beats", ia.options.phrase_beats, "beats per phrase")->capture_default_str();
  imp->add_option("--library-name", ia.options.library_name, "new library: its name")->capture_default_str();
  imp->add_option("--skeleton-name", ia.options.skeleton_name, "new library: its skeleton's name");
  imp->add_option("--drop-joint", ia.options.drop_joints, "new library: a joint of the first take to leave out, with its subtree");
  imp->add_option("--height", ia.options.height, "new library: rest-pose height in metres (default: the take's, scaled)");
  imp->add_flag("--float32", ia.float32, "store rotations as float32 (default float16)");
  std::string dir, model;
  CLI::App* chk = app.add_subcommand("check", "validate a library and report");
  chk->add_option("library", dir, "library folder")->required();
  chk->add_option("--model", model, "also check a model's K and dance ids against it");
  CLI::App* inf = app.add_subcommand("info", "describe a library as JSON");
  inf->add_option("library", dir, "library folder")->required();
  m2d::tool::add_version_flag(app, "m2d-library", {m2d::kDanceLibrary, m2d::kWeightFile});
  return m2d::tool::run_main("m2d-library", app, argc, argv, [&] {
    if (imp->parsed()) return run_import(ia);
    if (chk->parsed()) return run_check(dir, model);
    return run_info(dir);
  });
}
