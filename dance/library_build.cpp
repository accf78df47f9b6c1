// dance/library_build.h: m2d-library import.
#include "dance/library_build.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/beat_detect.h"
#include "dance/library.h"
#include "dance/skeleton_ops.h"

namespace m2d {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

double median(std::vector<double> v) {  // as numpy: the mean of the middle two for an even count
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::vector<double> diffs(const std::vector<double>& v) {
  std::vector<double> d;
  for (size_t i = 1; i < v.size(); ++i) d.push_back(v[i] - v[i - 1]);
  return d;
}

double round4(double x) { return std::round(x * 1e4) / 1e4; }

// The first take's skeleton without the dropped joints (and their subtrees), scaled.
Skeleton library_skeleton(const Skeleton& take, const LibraryImportOptions& o, const std::string& where) {
  std::vector<int> index(take.names.size(), -1);
  Skeleton s;
  for (size_t j = 0; j < take.names.size(); ++j) {
    const bool dropped = std::find(o.drop_joints.begin(), o.drop_joints.end(), take.names[j]) != o.drop_joints.end();
    if (dropped && j == 0) throw Error(Status::bad_argument, where + ": the root joint cannot be dropped");
    if (dropped || (j > 0 && index[take.parents[j]] < 0)) continue;
    index[j] = s.joints();
    s.names.push_back(take.names[j]);
    s.parents.push_back(j == 0 ? -1 : index[take.parents[j]]);
    s.offsets.push_back(take.offsets[j]);
  }
  for (const std::string& d : o.drop_joints)
    if (take.find(d) < 0) throw Error(Status::bad_argument, where + ": --drop-joint '" + d + "' is not a joint of the take");
  if (o.height > 0) {
    std::vector<float> y(s.names.size());
    for (size_t j = 0; j < y.size(); ++j) y[j] = (j == 0 ? 0 : y[s.parents[j]]) + s.offsets[j][1];
    const float stature = *std::max_element(y.begin(), y.end()) - *std::min_element(y.begin(), y.end());
    if (!(stature > 0)) throw Error(Status::bad_file, where + ": the rest pose has no height to scale");
    for (Vec3& v : s.offsets)
      for (float& c : v) c *= o.height / stature;
  }
  return s;
}

ojson skeleton_json(const Skeleton& s, const std::vector<int>& coco, const std::string& name) {
  ojson j;
  j["name"] = name;
  j["joints"] = s.names;
  j["parents"] = s.parents;
  ojson off = ojson::array();
  for (const Vec3& v : s.offsets) off.push_back({round4(v[0] * 1e2) / 1e2, round4(v[1] * 1e2) / 1e2, round4(v[2] * 1e2) / 1e2});
  j["offsets"] = off;
  ojson map = ojson::object();
  for (size_t k = 0; k < coco.size(); ++k) map[coco13_joint_names()[k]] = s.names[coco[k]];
  j["coco13"] = map;
  j["up_axis"] = "y";
  j["facing"] = "+z";
  j["units"] = "metres";
  return j;
}

// The mean facing (radians) of frames [0, n) of a motion.
float mean_facing(const Skeleton& s, const std::vector<int>& coco, const std::vector<float>& fk, int n) {
  const int J = s.joints();
  Vec3 l = {0, 0, 0}, r = {0, 0, 0};
  for (int f = 0; f < n; ++f)
    for (int k = 0; k < 3; ++k) {
      l[k] += fk[(size_t(f) * J + coco[7]) * 3 + k];
      r[k] += fk[(size_t(f) * J + coco[8]) * 3 + k];
    }
  return facing_yaw(l, r);
}

struct ImportedTake {
  ImportReport report;
  std::vector<ojson> phrases;
};

ImportedTake import_one(const TakeImport& t, const Skeleton& rig, const std::vector<int>& coco, const LibraryImportOptions& o,
                        const std::string& tmp) {
  const std::string where = t.bvh_path;
  BvhReadOptions ro;
  ro.scale = t.bvh_scale;
  BvhClip clip = read_bvh(t.bvh_path, ro);
  SkeletonMotion m = clip.motion;
  // A Frame Time of 0.008333 means 120 fps: rates within 0.1 % of a whole number are rounded.
  const float file_fps = std::fabs(m.fps - std::round(m.fps)) < 1e-3f * m.fps ? std::round(m.fps) : m.fps;
  const float src_fps = t.source_fps > 0 ? t.source_fps : file_fps;
  m.fps = src_fps;
  const int trim = static_cast<int>(t.trim_seconds * src_fps);
  const int first = t.skip_frames + trim, count = m.frames - t.skip_frames - 2 * trim;
  if (t.skip_frames < 0 || count < 2)
    throw Error(Status::bad_argument, where + ": " + std::to_string(m.frames) + " frames leave nothing after skipping " +
                                          std::to_string(t.skip_frames) + " and trimming " + std::to_string(trim) + " at each end");
  m = slice_motion(m, clip.skeleton.joints(), first, count);
  m = resample_motion(m, clip.skeleton.joints(), o.fps);
  m = retarget_motion(clip.skeleton, m, rig, map_by_name(clip.skeleton, rig, t.joint_map));
  const int J = rig.joints();
  std::vector<float> fk = forward_kinematics(rig, m);
  const float floor = floor_height(rig, coco, fk, m.frames);
  for (int f = 0; f < m.frames; ++f) m.root_translation[size_t(f) * 3 + 1] -= floor;

  std::vector<double> beats = t.beats;
  if (!t.have_beats) {
    // SPEC §7 on the frontal view of the take, facing fixed (that of the first 2 s) so that
    // turns stay visible as motion.
    fk = forward_kinematics(rig, m);
    const std::vector<float> yaw(m.frames, mean_facing(rig, coco, fk, std::min(m.frames, static_cast<int>(2 * o.fps))));
    const std::vector<float> p3 = coco13_positions(rig, coco, fk, m.frames, &yaw);
    std::vector<float> p2(size_t(m.frames) * kCoco13Joints * 2);
    for (size_t i = 0; i < size_t(m.frames) * kCoco13Joints; ++i) p2[2 * i] = p3[3 * i], p2[2 * i + 1] = p3[3 * i + 1];
    beats = detect_dance_beats(p2.data(), m.frames, kCoco13Joints, o.fps, DanceBeatConfig{});
  }
  const double last = (m.frames - 1) / static_cast<double>(o.fps);
  for (size_t i = 0; i < beats.size(); ++i)
    if (!std::isfinite(beats[i]) || beats[i] < 0 || beats[i] > last || (i > 0 && !(beats[i] > beats[i - 1])))
      throw Error(Status::bad_argument, where + ": beat " + std::to_string(i) + " (" + std::to_string(beats[i]) +
                                            " s) is not increasing inside the take's [0, " + std::to_string(last) + "] s");

  ImportedTake out;
  out.report.id = t.id;
  out.report.seconds = m.frames / static_cast<double>(o.fps);
  out.report.beats = static_cast<int>(beats.size());
  out.report.median_interval = beats.size() > 1 ? median(diffs(beats)) : 0;
  const std::vector<std::vector<double>> cuts = cut_dance_phrases(beats, o.phrase_beats);
  for (size_t n = 0; n < cuts.size(); ++n) {
    const std::vector<double>& b = cuts[n];
    const double pad = 0.5 * median(diffs(b));
    const int f0 = std::max(0, static_cast<int>(std::floor((b.front() - pad) * o.fps)));
    const int f1 = std::min(m.frames - 1, static_cast<int>(std::ceil((b.back() + pad) * o.fps)));
    SkeletonMotion c = slice_motion(m, J, f0, f1 - f0 + 1);
    // Each phrase faces +z on average and is centred on its mean root position: any phrase
    // may follow any other, and assembly aligns the roots at the boundaries.
    const std::vector<float> cfk = forward_kinematics(rig, c);
    rotate_motion_yaw(c, J, -mean_facing(rig, coco, cfk, c.frames));
    double mx = 0, mz = 0;
    for (int f = 0; f < c.frames; ++f) mx += c.root_translation[size_t(f) * 3], mz += c.root_translation[size_t(f) * 3 + 2];
    for (int f = 0; f < c.frames; ++f) {
      c.root_translation[size_t(f) * 3] -= static_cast<float>(mx / c.frames);
      c.root_translation[size_t(f) * 3 + 2] -= static_cast<float>(mz / c.frames);
    }
    char num[16];
    std::snprintf(num, sizeof num, "%02d", static_cast<int>(n));
    const std::string pid = t.id + "-" + num;
    const std::string root_file = "clips/" + pid + ".root.npy", rot_file = "clips/" + pid + ".rot.npy";
    write_file_atomic((fs::path(tmp) / root_file).string(), npy_serialize_f32(c.root_translation.data(), {c.frames, 3}));
    write_file_atomic((fs::path(tmp) / rot_file).string(),
                      o.float16 ? npy_serialize_f16(c.rotations.data(), {c.frames, J, 4})
                                : npy_serialize_f32(c.rotations.data(), {c.frames, J, 4}));
    const double t0 = f0 / static_cast<double>(o.fps);
    ojson e;
    e["id"] = pid;
    e["name"] = t.name + " #" + std::to_string(n + 1);
    e["style"] = t.style;
    e["beats"] = static_cast<int>(b.size()) - 1;
    e["frame_rate"] = o.fps;
    ojson bt = ojson::array();
    for (double x : b) bt.push_back(round4(x - t0));
    e["beat_times"] = bt;
    e["tempo"] = std::round(60.0 / median(diffs(b)) * 100) / 100;
    e["root"] = root_file;
    e["rotations"] = rot_file;
    char src[160];
    std::snprintf(src, sizeof src, " at %g fps, %.3f-%.3f s", src_fps, b.front() + t.skip_frames / src_fps + trim / src_fps,
                  b.back() + t.skip_frames / src_fps + trim / src_fps);
    e["source"] = t.source + src;
    e["license"] = t.license;
    out.phrases.push_back(std::move(e));
  }
  out.report.phrases = static_cast<int>(cuts.size());
  return out;
}

}  // namespace

std::vector<std::vector<double>> cut_dance_phrases(const std::vector<double>& beats, int phrase_beats) {
  std::vector<std::vector<double>> out;
  if (beats.size() < 5) return out;
  const double med = median(diffs(beats));
  std::vector<std::vector<double>> runs(1, {beats[0]});
  for (size_t i = 1; i < beats.size(); ++i) {
    const double d = beats[i] - beats[i - 1];
    if (0.4 * med <= d && d <= 2.2 * med) runs.back().push_back(beats[i]);
    else runs.push_back({beats[i]});
  }
  for (const std::vector<double>& run : runs) {
    const int len = static_cast<int>(run.size()) - 1;  // intervals
    int i = 0;
    while (len - i >= 4) {
      int n = std::min(phrase_beats, len - i);
      const int rest = len - i - n;
      if (rest < 4 && rest > 0 && n + rest <= 16) n = len - i;  // absorb a short tail
      out.emplace_back(run.begin() + i, run.begin() + i + n + 1);
      i += n;
    }
  }
  return out;
}

std::vector<double> read_beat_file(const std::string& path) {
  ojson j;
  try {
    j = ojson::parse(read_file(path));
  } catch (const ojson::exception& e) {
    throw Error(Status::bad_file, path + ": not valid JSON: " + e.what());
  }
  const ojson* arr = &j;
  if (j.is_object() && j.contains("beats")) arr = &j["beats"];
  if (!arr->is_array()) throw Error(Status::bad_file, path + ": no beat times (an array of seconds, or an object with 'beats')");
  std::vector<double> out;
  for (const ojson& v : *arr) {
    if (!v.is_number()) throw Error(Status::bad_file, path + ": beat times must be numbers (seconds)");
    out.push_back(v.get<double>());
  }
  return out;
}

std::vector<ImportReport> import_takes(const std::string& dir, const std::vector<TakeImport>& takes,
                                       const LibraryImportOptions& o) {
  if (!(o.fps > 0 && o.fps <= 240)) throw Error(Status::bad_argument, "import: --fps must be in (0, 240]");
  if (o.phrase_beats < 4 || o.phrase_beats > 16) throw Error(Status::bad_argument, "import: --phrase-beats must be in [4, 16]");
  if (takes.empty()) throw Error(Status::bad_argument, "import: no BVH files given");
  const fs::path target = fs::absolute(dir).lexically_normal();
  const fs::path tmp = target.string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  std::vector<ImportReport> reports;
  try {
    ojson doc;
    Skeleton rig;
    std::vector<int> coco;
    if (fs::exists(target / "library.json")) {
      const DanceLibrary lib = DanceLibrary::load(target.string());
      lib.require_rotations("m2d-library import into " + target.string());
      fs::copy(target, tmp, fs::copy_options::recursive);
      doc = ojson::parse(read_file((tmp / "library.json").string()));
      rig = lib.rig();
      coco = lib.coco13_joints();
    } else {
      fs::create_directories(tmp / "clips");
      BvhReadOptions ro;
      ro.scale = takes[0].bvh_scale;
      const BvhClip first = read_bvh(takes[0].bvh_path, ro);
      rig = library_skeleton(first.skeleton, o, takes[0].bvh_path);
      coco = find_coco13_joints(rig);
      doc["format"] = "m2d-dance-library";
      doc["version"] = 2;
      doc["name"] = o.library_name;
      doc["skeleton"] = skeleton_json(rig, coco, o.skeleton_name.empty() ? fs::path(takes[0].bvh_path).stem().string() : o.skeleton_name);
      doc["phrases"] = ojson::array();
      // The rounded offsets are what the library stores: use them from here on.
      rig.offsets.clear();
      for (const auto& v : doc["skeleton"]["offsets"]) rig.offsets.push_back({v[0].get<float>(), v[1].get<float>(), v[2].get<float>()});
    }
    fs::create_directories(tmp / "clips");
    for (const TakeImport& t : takes) {
      if (t.style.empty()) throw Error(Status::bad_argument, t.bvh_path + ": a style is required (--style)");
      TakeImport take = t;
      if (take.id.empty()) take.id = fs::path(t.bvh_path).stem().stem().string();
      if (take.name.empty()) take.name = take.id;
      if (take.source.empty()) take.source = fs::path(t.bvh_path).filename().string();
      for (const auto& e : doc["phrases"])
        if (e["id"].get<std::string>().rfind(take.id + "-", 0) == 0)
          throw Error(Status::bad_argument, t.bvh_path + ": the library already has phrases of take id '" + take.id + "'");
      ImportedTake it = import_one(take, rig, coco, o, tmp.string());
      for (ojson& e : it.phrases) doc["phrases"].push_back(std::move(e));
      reports.push_back(it.report);
    }
    if (doc["phrases"].empty()) throw Error(Status::bad_file, "import: no phrases found (too few regular dance beats in the takes)");
    write_file_atomic((tmp / "library.json").string(), doc.dump(1) + "\n");
    DanceLibrary::load(tmp.string());  // the written library passes every rule
    const fs::path old = target.string() + ".old-" + std::to_string(::getpid());
    const bool had = fs::exists(target);
    if (had) fs::rename(target, old);
    fs::rename(tmp, target);
    if (had) fs::remove_all(old, ec);
  } catch (const fs::filesystem_error& e) {
    fs::remove_all(tmp, ec);
    throw Error(Status::io_error, target.string() + ": " + e.what());
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  return reports;
}

}  // namespace m2d
