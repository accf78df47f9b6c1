#include "dance/library.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <xxhash.h>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "common/version.h"
#include "dance/skeleton_ops.h"

namespace m2d {
namespace {

using nlohmann::json;
constexpr int kLibraryVersion = formats::dance_library;  // common/version.h: the newest this build reads; 1 still loads
constexpr int kMaxPhraseBeats = 64;

[[noreturn]] void fail(Status s, const std::string& where, const std::string& what) {
  throw Error(s, where + ": " + what);
}

const json& need(const json& obj, const char* key, const std::string& where) {
  auto it = obj.find(key);
  if (it == obj.end()) fail(Status::bad_file, where, std::string("missing field '") + key + "'");
  return *it;
}

std::string need_string(const json& obj, const char* key, const std::string& where) {
  const json& v = need(obj, key, where);
  if (!v.is_string() || v.get<std::string>().empty())
    fail(Status::bad_file, where, std::string("field '") + key + "' must be a non-empty string");
  return v.get<std::string>();
}

double need_number(const json& obj, const char* key, const std::string& where) {
  const json& v = need(obj, key, where);
  if (!v.is_number()) fail(Status::bad_file, where, std::string("field '") + key + "' must be a number");
  return v.get<double>();
}

std::string opt_string(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it != obj.end() && it->is_string() ? it->get<std::string>() : std::string();
}

void check_beats_inside(const DancePhrase& p, int frames, const std::string& where) {
  const double dur = (frames - 1) / static_cast<double>(p.frame_rate);
  if (p.beat_times.front() < 0 || p.beat_times.back() > dur + 1e-6)
    fail(Status::bad_file, where, "beat_times [" + std::to_string(p.beat_times.front()) + ", " +
                                      std::to_string(p.beat_times.back()) + "] s fall outside the clip (" +
                                      std::to_string(dur) + " s)");
}

// Version 2 skeleton: parents, offsets (metres) and the coco13 map, validated.
void parse_rig(const json& skel, const std::string& where, const std::vector<std::string>& names, Skeleton& rig,
               std::vector<int>& coco) {
  const std::string w = where + ": skeleton";
  const json& parents = need(skel, "parents", w);
  const json& offsets = need(skel, "offsets", w);
  if (!parents.is_array() || parents.size() != names.size())
    fail(Status::bad_file, w, "parents must hold one integer per joint (" + std::to_string(names.size()) + ")");
  if (!offsets.is_array() || offsets.size() != names.size())
    fail(Status::bad_file, w, "offsets must hold one [x, y, z] per joint (" + std::to_string(names.size()) + ")");
  rig.names = names;
  for (size_t j = 0; j < names.size(); ++j) {
    if (!parents[j].is_number_integer()) fail(Status::bad_file, w, "parents[" + std::to_string(j) + "] is not an integer");
    rig.parents.push_back(parents[j].get<int>());
    const json& o = offsets[j];
    if (!o.is_array() || o.size() != 3 || !o[0].is_number() || !o[1].is_number() || !o[2].is_number())
      fail(Status::bad_file, w, "offsets[" + std::to_string(j) + "] is not [x, y, z]");
    rig.offsets.push_back({o[0].get<float>(), o[1].get<float>(), o[2].get<float>()});
  }
  try {
    rig.validate();
  } catch (const Error& e) {
    fail(Status::bad_file, where, e.what());
  }
  const json& map = need(skel, "coco13", w);
  if (!map.is_object()) fail(Status::bad_file, w, "coco13 must map each of the 13 coco joints to a skeleton joint");
  coco.clear();
  for (const std::string& c : coco13_joint_names()) {
    auto it = map.find(c);
    if (it == map.end() || !it->is_string()) fail(Status::bad_file, w, "coco13 has no joint for '" + c + "'");
    const int j = rig.find(it->get<std::string>());
    if (j < 0) fail(Status::bad_file, w, "coco13 maps '" + c + "' to '" + it->get<std::string>() + "', which is not a joint");
    coco.push_back(j);
  }
}

// Version 2 clip: root [F, 3] and rotations [F, J, 4] (float16 or float32), finite, unit
// quaternions within float16 rounding (renormalised); coco13 positions by forward kinematics.
void load_rotation_clip(const json& e, const std::string& where, const std::string& dir, const Skeleton& rig,
                        const std::vector<int>& coco, DancePhrase& p) {
  namespace fs = std::filesystem;
  p.root_file = need_string(e, "root", where);
  p.rotations_file = need_string(e, "rotations", where);
  const std::string root_path = (fs::path(dir) / p.root_file).string();
  const std::string rot_path = (fs::path(dir) / p.rotations_file).string();
  for (const std::string& f : {root_path, rot_path})
    if (!fs::exists(f)) fail(Status::io_error, where, "clip file '" + f + "' not found");
  const NpyArray root = npy_read(root_path), rot = npy_read(rot_path);
  const int J = rig.joints();
  if (root.shape.size() != 2 || root.shape[1] != 3 || root.shape[0] < 2)
    fail(Status::bad_file, root_path, "root translation must be [frames >= 2, 3]");
  if (rot.shape.size() != 3 || rot.shape[0] != root.shape[0] || rot.shape[1] != J || rot.shape[2] != 4)
    fail(Status::bad_file, rot_path, "rotations must be [" + std::to_string(root.shape[0]) + ", " + std::to_string(J) +
                                         ", 4] (the root's frames, the skeleton's joints, x y z w)");
  SkeletonMotion& m = p.motion;
  m.fps = p.frame_rate;
  m.frames = static_cast<int>(root.shape[0]);
  m.root_translation = root.to_float();
  m.rotations = rot.to_float();
  for (float v : m.root_translation)
    if (!std::isfinite(v)) fail(Status::bad_file, root_path, "holds a non-finite value");
  for (size_t i = 0; i < m.rotations.size(); i += 4) {
    float* q = &m.rotations[i];
    const double n = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3]);
    if (!std::isfinite(n) || n < 0.9 || n > 1.1)
      fail(Status::bad_file, rot_path, "frame " + std::to_string(i / 4 / J) + ", joint '" + rig.names[(i / 4) % J] +
                                           "': not a unit quaternion (norm " + std::to_string(n) + ")");
    for (int k = 0; k < 4; ++k) q[k] = static_cast<float>(q[k] / n);
  }
  check_beats_inside(p, m.frames, where);
  p.data.frames = m.frames;
  p.data.joints = kCoco13Joints;
  p.data.positions = coco13_positions(rig, coco, forward_kinematics(rig, m), m.frames);
}

}  // namespace

const std::vector<std::string>& coco13_joint_names() {
  static const std::vector<std::string> names = {
      "head",       "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
      "left_wrist", "right_wrist",   "left_hip",       "right_hip",  "left_knee",
      "right_knee", "left_ankle",    "right_ankle"};
  return names;
}

const std::vector<int>& coco13_parents() {
  static const std::vector<int> parents = {-1, -1, -1, 1, 2, 3, 4, -1, -1, 7, 8, 9, 10};
  return parents;
}

const std::vector<std::pair<int, int>>& coco13_bones() {
  static const std::vector<std::pair<int, int>> bones = {
      {0, 1}, {0, 2}, {1, 2}, {1, 3}, {3, 5}, {2, 4}, {4, 6}, {1, 7},
      {2, 8}, {7, 8}, {7, 9}, {9, 11}, {8, 10}, {10, 12}};
  return bones;
}

DanceLibrary DanceLibrary::load(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string index_path = (fs::path(dir) / "library.json").string();
  if (!fs::is_directory(dir)) fail(Status::io_error, dir, "dance library folder not found");
  if (!fs::exists(index_path)) fail(Status::io_error, index_path, "not found (a dance library folder holds library.json)");
  json doc;
  const std::string index_text = read_file(index_path);
  try {
    doc = json::parse(index_text);
  } catch (const json::exception& e) {
    fail(Status::bad_file, index_path, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object()) fail(Status::bad_file, index_path, "top level must be an object");
  if (opt_string(doc, "format") != "m2d-dance-library")
    fail(Status::bad_file, index_path, "field 'format' must be \"m2d-dance-library\"");
  const double version = need_number(doc, "version", index_path);
  if (version != 1 && version != kLibraryVersion)
    fail(Status::unsupported, index_path,
         "version " + doc["version"].dump() + " is not the one this build reads (1 or " + std::to_string(kLibraryVersion) +
             "); rebuild it with m2d-library import");

  DanceLibrary lib;
  lib.dir_ = dir;
  lib.index_checksum_ = XXH64(index_text.data(), index_text.size(), 0);
  lib.version_ = static_cast<int>(version);
  lib.name_ = opt_string(doc, "name");
  const json& skel = need(doc, "skeleton", index_path);
  if (!skel.is_object()) fail(Status::bad_file, index_path, "field 'skeleton' must be an object");
  lib.skeleton_ = need_string(skel, "name", index_path + ": skeleton");
  const json& joints = need(skel, "joints", index_path + ": skeleton");
  if (!joints.is_array() || joints.empty()) fail(Status::bad_file, index_path, "skeleton.joints must be a non-empty array");
  for (const json& j : joints) {
    if (!j.is_string()) fail(Status::bad_file, index_path, "skeleton.joints must hold strings");
    lib.joint_names_.push_back(j.get<std::string>());
  }
  if (lib.version_ == 1 && lib.skeleton_ == "coco13" && lib.joint_names_ != coco13_joint_names())
    fail(Status::bad_file, index_path, "skeleton 'coco13' must list the 13 joints in the order of docs/dance_library.md");
  if (lib.version_ == 1 && lib.skeleton_ != "coco13" && lib.joint_names_.size() != static_cast<size_t>(kCoco13Joints))
    fail(Status::bad_file, index_path, "a version 1 library stores the 13 coco13 joints");
  if (lib.version_ >= 2) parse_rig(skel, index_path, lib.joint_names_, lib.rig_, lib.coco13_);

  const json& list = need(doc, "phrases", index_path);
  if (!list.is_array() || list.empty()) fail(Status::bad_file, index_path, "field 'phrases' must be a non-empty array");
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < list.size(); ++i) {
    const json& e = list[i];
    std::string where = index_path + ": phrases[" + std::to_string(i) + "]";
    if (!e.is_object()) fail(Status::bad_file, where, "must be an object");
    DancePhrase p;
    p.id = need_string(e, "id", where);
    where += " ('" + p.id + "')";
    auto dup = seen.find(p.id);
    if (dup != seen.end())
      fail(Status::bad_file, where, "duplicate id, also used by phrases[" + std::to_string(dup->second) + "]");
    seen.emplace(p.id, i);
    p.name = e.contains("name") ? need_string(e, "name", where) : p.id;
    p.style = need_string(e, "style", where);
    const double beats = need_number(e, "beats", where);
    if (beats != std::floor(beats) || beats < 1 || beats > kMaxPhraseBeats)
      fail(Status::bad_file, where, "beats = " + e["beats"].dump() + " is not an integer in [1, " + std::to_string(kMaxPhraseBeats) + "]");
    p.beats = static_cast<int>(beats);
    p.clip = lib.version_ >= 2 ? opt_string(e, "clip") : need_string(e, "clip", where);
    p.frame_rate = static_cast<float>(need_number(e, "frame_rate", where));
    if (!(p.frame_rate > 0 && p.frame_rate <= 1000)) fail(Status::bad_file, where, "frame_rate must be in (0, 1000]");
    p.skeleton = e.contains("skeleton") ? need_string(e, "skeleton", where) : lib.skeleton_;
    if (p.skeleton != lib.skeleton_)
      fail(Status::bad_file, where, "skeleton '" + p.skeleton + "' differs from the library's '" + lib.skeleton_ + "'");
    const json& bt = need(e, "beat_times", where);
    if (!bt.is_array() || bt.size() != static_cast<size_t>(p.beats) + 1)
      fail(Status::bad_file, where, "beat_times must hold beats + 1 = " + std::to_string(p.beats + 1) + " numbers (the beats and the end boundary)");
    for (const json& t : bt) {
      if (!t.is_number()) fail(Status::bad_file, where, "beat_times must hold numbers");
      const double v = t.get<double>();
      if (!p.beat_times.empty() && !(v > p.beat_times.back()))
        fail(Status::bad_file, where, "beat_times must be strictly increasing");
      p.beat_times.push_back(v);
    }
    p.source = opt_string(e, "source");
    p.license = opt_string(e, "license");
    if (lib.version_ >= 2) {
      load_rotation_clip(e, where, dir, lib.rig_, lib.coco13_, p);
      lib.phrases_.push_back(std::move(p));
      continue;
    }

    const std::string clip_path = (fs::path(dir) / p.clip).string();
    if (!fs::exists(clip_path)) fail(Status::io_error, where, "clip '" + clip_path + "' not found");
    NpyArray arr = npy_read(clip_path);
    const int64_t nj = static_cast<int64_t>(lib.joint_names_.size());
    if (arr.shape.size() != 3 || arr.shape[1] != nj || arr.shape[2] != 3 || arr.shape[0] < 2)
      fail(Status::bad_file, clip_path, "clip must be [frames >= 2, " + std::to_string(nj) + ", 3] joint positions");
    p.data.frames = static_cast<int>(arr.shape[0]);
    p.data.joints = static_cast<int>(nj);
    p.data.positions = arr.to_float();
    for (float v : p.data.positions)
      if (!std::isfinite(v)) fail(Status::bad_file, clip_path, "clip holds a non-finite position");
    check_beats_inside(p, p.data.frames, where);
    lib.phrases_.push_back(std::move(p));
  }
  return lib;
}

void DanceLibrary::check_model(const ModelConfig& config, const std::string& model_name) const {
  const int k = config.arch.num_classes;
  if (k != size())
    throw Error(Status::bad_argument,
                model_name + ": the model predicts K = " + std::to_string(k) + " dance phrases but library '" + dir_ +
                    "' has " + std::to_string(size()) + "; use the library the model was trained for, or make a model with K = " +
                    std::to_string(size()));
  if (!config.dance_ids.empty()) {
    if (config.dance_ids.size() != phrases_.size())
      throw Error(Status::bad_file, model_name + ": m2d.model.dance_ids has " + std::to_string(config.dance_ids.size()) +
                                        " entries, expected K = " + std::to_string(k));
    for (size_t i = 0; i < phrases_.size(); ++i)
      if (config.dance_ids[i] != phrases_[i].id)
        throw Error(Status::bad_argument, model_name + ": dance id " + std::to_string(i) + " is '" + config.dance_ids[i] +
                                              "' but library '" + dir_ + "' has '" + phrases_[i].id +
                                              "' there; the model was trained for another library");
  }
}

void DanceLibrary::require_rotations(const std::string& what) const {
  if (!has_rotations())
    throw Error(Status::unsupported, what + " needs joint rotations, but dance library '" + dir_ +
                                         "' is version 1 (joint positions only); rebuild it from BVH with m2d-library import");
}

int DanceLibrary::find(const std::string& id) const {
  for (size_t i = 0; i < phrases_.size(); ++i)
    if (phrases_[i].id == id) return static_cast<int>(i);
  return -1;
}

}  // namespace m2d
