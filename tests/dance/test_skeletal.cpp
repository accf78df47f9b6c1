// The skeletal side of the dance library: float16 NPY, skeleton operations and retargeting,
// library format v2 (import from generated BVH takes, validation, version 1 still loading),
// assembly with slerp crossfades and root alignment, the continuity and foot-skate measures,
// and m2d-library's import / check / info.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <sys/wait.h>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/library.h"
#include "dance/beat_detect.h"
#include "dance/library_build.h"
#include "dance/motion.h"
#include "dance/motion_metrics.h"
#include "dance/skeleton_ops.h"
#include "bvh_helpers.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

// Takes A (walks +z, facing +z) and B (walks +x, turning) as a library in `dir`, beats given.
std::string make_library(const std::string& name) {
  const std::string dir = m2d_test::temp_dir(name);
  m2d_test::BvhTake a, b;
  a.travel_z = 30;
  b.travel_x = 20;
  b.yaw0 = 90;
  b.yaw_rate = 20;
  b.period = 0.45;
  std::vector<TakeImport> takes;
  int n = 0;
  for (const m2d_test::BvhTake& t : {a, b}) {
    TakeImport ti;
    ti.bvh_path = dir + "/take" + std::to_string(n) + ".bvh";
    write_file_atomic(ti.bvh_path, m2d_test::humanoid_bvh(t));
    ti.id = n == 0 ? "walk" : "turn";
    ti.style = n == 0 ? "walking" : "turning";
    ti.bvh_scale = 0.01f;
    ti.have_beats = true;
    for (double x = t.first_beat - ti.trim_seconds; x < t.seconds - 2 * ti.trim_seconds - 0.2; x += t.period) ti.beats.push_back(x);
    takes.push_back(ti);
    ++n;
  }
  LibraryImportOptions o;
  o.library_name = name;
  import_takes(dir + "/lib", takes, o);
  return dir + "/lib";
}

using m2d_test::Ran;
using m2d_test::run;

// The largest value of v over each boundary's crossfade (the blend_seconds before it) and the
// frames next to it.
double max_near(const std::vector<double>& v, const std::vector<double>& times, float fps) {
  const double blend = AssemblyOptions{}.blend_seconds;
  double m = 0;
  for (double t : times) {
    const int f = static_cast<int>(std::lround(t * fps));
    for (int i = f - 3 - static_cast<int>(std::lround(blend * fps)); i <= f + 2; ++i)
      if (i >= 0 && i < static_cast<int>(v.size())) m = std::max(m, v[i]);
  }
  return m;
}

std::vector<PhraseChoice> alternate(const DanceLibrary& lib, int count, double period) {
  std::vector<PhraseChoice> out;
  double t = 0.5;
  for (int i = 0; i < count; ++i) {
    const int d = i % 2 == 0 ? 0 : lib.size() - 1;  // a walk phrase, then a turn phrase
    PhraseChoice p;
    p.dance = d;
    for (int b = 0; b < lib.phrase(d).beats; ++b) p.beats.push_back(t + b * period);
    t += lib.phrase(d).beats * period;
    p.end = t;
    out.push_back(p);
  }
  return out;
}

}  // namespace

TEST_CASE("npy: float16 round trip") {
  const std::vector<float> v = {0.f, -0.f, 1.f, -0.7071068f, 0.33333334f, 65504.f, 1e-6f, 6.1e-5f, 70000.f, -3.25f};
  const std::string img = npy_serialize_f16(v.data(), {static_cast<int64_t>(v.size())});
  const NpyArray a = npy_parse("h.npy", reinterpret_cast<const uint8_t*>(img.data()), img.size());
  CHECK(a.dtype == NpyDtype::f16);
  const std::vector<float> r = a.to_float();
  for (size_t i = 0; i < v.size(); ++i) {
    CAPTURE(v[i]);
    if (v[i] > 65504.f) CHECK(std::isinf(r[i]));
    else CHECK(std::fabs(r[i] - v[i]) <= std::max(6e-8f, std::fabs(v[i]) * 1e-3f));
  }
  CHECK(r[1] == 0.f);
  CHECK(std::signbit(r[1]));
}

TEST_CASE("skeleton ops: resampling, yaw and facing") {
  CHECK(facing_yaw({0.1f, 0, 0}, {-0.1f, 0, 0}) == doctest::Approx(0));               // left hip at +x: facing +z
  CHECK(facing_yaw({0, 0, -0.1f}, {0, 0, 0.1f}) == doctest::Approx(M_PI / 2));         // facing +x
  m2d_test::BvhTake t;
  t.seconds = 1;
  t.yaw_rate = 90;
  t.travel_z = 50;
  BvhReadOptions o;
  const BvhClip c = parse_bvh(m2d_test::humanoid_bvh(t), "t.bvh", o);
  const int J = c.skeleton.joints();
  const SkeletonMotion r = resample_motion(c.motion, J, 30);
  CHECK(r.frames == 31);
  for (int f = 0; f < r.frames; f += 5) {
    CAPTURE(f);
    // Equal to the source at the same time up to the 4-frame box low-pass (a slow swing here).
    for (int k = 0; k < 4 * J; ++k) CHECK(std::fabs(r.rotations[f * J * 4 + k] - c.motion.rotations[f * 4 * J * 4 + k]) < 0.01);
  }
  SkeletonMotion turned = r;
  rotate_motion_yaw(turned, J, static_cast<float>(M_PI / 2));
  const std::vector<float> p0 = forward_kinematics(c.skeleton, r), p1 = forward_kinematics(c.skeleton, turned);
  // A quarter turn about y: (x, z) -> (z, -x).
  for (int k = 0; k < J; ++k) {
    CHECK(p1[k * 3] == doctest::Approx(p0[k * 3 + 2]).epsilon(1e-4));
    CHECK(p1[k * 3 + 2] == doctest::Approx(-p0[k * 3]).epsilon(1e-4));
  }
}

TEST_CASE("retarget: another rest pose keeps the world bone directions") {
  // Source: arms hang down at rest; target: T-pose. Same motion, different rest conventions.
  Skeleton src, dst;
  src.names = dst.names = {"root", "shoulder", "elbow", "wrist"};
  src.parents = dst.parents = {-1, 0, 1, 2};
  src.offsets = {{0, 0, 0}, {0.2f, 0.3f, 0}, {0, -0.3f, 0}, {0, -0.25f, 0}};
  dst.offsets = {{0, 0, 0}, {0.2f, 0.3f, 0}, {0.3f, 0, 0}, {0.25f, 0, 0}};
  dst.names[0] = "hips";  // different names force the general path
  SkeletonMotion m;
  m.frames = 20;
  m.fps = 30;
  m.root_translation.assign(60, 0.f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int f = 0; f < m.frames; ++f)
    for (int j = 0; j < 4; ++j) {
      const Quat q = quat_from_axis_angle({u(rng), u(rng), u(rng)}, 1.5f * u(rng));
      m.rotations.insert(m.rotations.end(), q.begin(), q.end());
    }
  const std::vector<int> map = {0, 1, 2, 3};
  const SkeletonMotion r = retarget_motion(src, m, dst, map);
  const std::vector<float> ps = forward_kinematics(src, m), pd = forward_kinematics(dst, r);
  for (int f = 0; f < m.frames; ++f)
    for (int j = 2; j < 4; ++j) {
      CAPTURE(f);
      CAPTURE(j);
      Vec3 ds, dd;
      for (int k = 0; k < 3; ++k) {
        ds[k] = ps[(f * 4 + j) * 3 + k] - ps[(f * 4 + j - 1) * 3 + k];
        dd[k] = pd[(f * 4 + j) * 3 + k] - pd[(f * 4 + j - 1) * 3 + k];
      }
      const float ns = std::sqrt(ds[0] * ds[0] + ds[1] * ds[1] + ds[2] * ds[2]);
      const float nd = std::sqrt(dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]);
      CHECK((ds[0] * dd[0] + ds[1] * dd[1] + ds[2] * dd[2]) / (ns * nd) == doctest::Approx(1).epsilon(1e-4));
    }
}

TEST_CASE("library v2: import, load, validation; version 1 still loads") {
  const std::string dir = make_library("v2");
  const DanceLibrary lib = DanceLibrary::load(dir);
  CHECK(lib.version() == 2);
  REQUIRE(lib.has_rotations());
  CHECK(lib.rig().joints() == m2d_test::kHumanoidJoints);
  CHECK(lib.size() >= 4);
  CHECK(lib.phrase(0).id == "walk-00");
  CHECK(lib.phrase(lib.size() - 1).id.rfind("turn-", 0) == 0);
  for (const DancePhrase& p : lib.phrases()) {
    CAPTURE(p.id);
    CHECK(p.motion.frames == p.data.frames);
    CHECK(p.data.joints == kCoco13Joints);
    CHECK(p.beats >= 4);
    // The phrase faces +z on average and stands on the floor.
    const std::vector<float> fk = forward_kinematics(lib.rig(), p.motion);
    float yl = 0;
    for (int f = 0; f < p.motion.frames; ++f) yl += fk[(size_t(f) * lib.rig().joints() + lib.rig().find("LeftFoot_end")) * 3 + 1];
    CHECK(yl / p.motion.frames == doctest::Approx(0).epsilon(0.01));
    double sx = 0, sz = 0;
    for (int f = 0; f < p.data.frames; ++f) {
      const float* q = p.data.frame(f);
      sx += q[8 * 3] - q[7 * 3];  // right hip - left hip: -x when facing +z
      sz += q[8 * 3 + 2] - q[7 * 3 + 2];
    }
    CHECK(sx < 0);
    CHECK(std::fabs(sz) < 0.05 * std::fabs(sx));
  }
  // Validation: a broken quaternion, a wrong shape, a missing coco13 map.
  const std::string bad = m2d_test::temp_dir("v2_bad");
  std::filesystem::remove_all(bad);
  std::filesystem::copy(dir, bad, std::filesystem::copy_options::recursive);
  const std::string rot = bad + "/" + lib.phrase(0).rotations_file;
  std::vector<float> zeros(static_cast<size_t>(lib.phrase(0).motion.frames) * lib.rig().joints() * 4, 0.f);
  npy_write_f32(rot, zeros.data(), {lib.phrase(0).motion.frames, lib.rig().joints(), 4});
  CHECK_THROWS_WITH_AS(DanceLibrary::load(bad), doctest::Contains("not a unit quaternion"), Error);
  npy_write_f32(rot, zeros.data(), {lib.phrase(0).motion.frames, 4, lib.rig().joints()});
  CHECK_THROWS_WITH_AS(DanceLibrary::load(bad), doctest::Contains("rotations must be ["), Error);
  std::filesystem::copy(dir + "/" + lib.phrase(0).rotations_file, rot, std::filesystem::copy_options::overwrite_existing);
  nlohmann::json j = nlohmann::json::parse(read_file(bad + "/library.json"));
  j["skeleton"].erase("coco13");
  write_file_atomic(bad + "/library.json", j.dump());
  CHECK_THROWS_WITH_AS(DanceLibrary::load(bad), doctest::Contains("missing field 'coco13'"), Error);
  j["version"] = 3;
  write_file_atomic(bad + "/library.json", j.dump());
  CHECK_THROWS_WITH_AS(DanceLibrary::load(bad), doctest::Contains("version 3 is not the one this build reads"), Error);

  // Version 1: positions only; skeletal outputs say what they need.
  const DanceLibrary v1 = DanceLibrary::load(m2d_test::write_library("v1", {{"a", "salsa", 4}}));
  CHECK(!v1.has_rotations());
  PhraseChoice p{{0.5, 1.0, 1.5, 2.0}, 2.5, 0};
  CHECK(assemble_motion({p}, 3, v1, AssemblyOptions{}).joints == kCoco13Joints);
  CHECK_THROWS_WITH_AS(assemble_skeleton_motion({p}, 3, v1, AssemblyOptions{}),
                       doctest::Contains("needs joint rotations, but dance library"), Error);
}

TEST_CASE("assembly: slerp crossfades, no root jump or turn at the boundaries, in place") {
  const DanceLibrary lib = DanceLibrary::load(make_library("asm"));
  const std::vector<PhraseChoice> ph = alternate(lib, 6, 0.48);
  AssemblyOptions o;
  o.fps = 60;
  const double duration = ph.back().end + 0.5;
  const SkeletalAssembly a = assemble_skeleton_motion(ph, duration, lib, o);
  REQUIRE(a.boundaries.size() == 5);
  CHECK(a.motion.frames == static_cast<int>(std::ceil(duration * 60)));
  // Unit quaternions throughout.
  for (size_t i = 0; i < a.motion.rotations.size(); i += 4) {
    const float* q = &a.motion.rotations[i];
    REQUIRE(std::fabs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) < 1e-4);
  }
  const std::vector<int>& coco = lib.coco13_joints();
  const int J = lib.rig().joints();
  // Inside the clips: the walk moves 0.3 m/s, the turn 0.2 m/s and 20 deg/s (time-warped a little).
  double clip_root = 0, clip_turn = 0, clip_vel = 0;
  for (const DancePhrase& p : lib.phrases()) {
    const std::vector<float> fk = forward_kinematics(lib.rig(), p.motion);
    for (double v : root_speeds(p.motion)) clip_root = std::max(clip_root, v);
    for (double v : turn_rates(fk, p.motion.frames, J, coco[7], coco[8], p.motion.fps)) clip_turn = std::max(clip_turn, v);
    for (double v : velocity_jumps(fk, p.motion.frames, J, p.motion.fps)) clip_vel = std::max(clip_vel, v);
  }
  CHECK(clip_root == doctest::Approx(0.3).epsilon(0.1));
  const std::vector<float> fk = forward_kinematics(lib.rig(), a.motion);
  const std::vector<double> root = root_speeds(a.motion);
  const std::vector<double> turn = turn_rates(fk, a.motion.frames, J, coco[7], coco[8], 60);
  const std::vector<double> vel = velocity_jumps(fk, a.motion.frames, J, 60);
  CHECK(max_near(root, a.boundaries, 60) < 1.5 * clip_root);
  CHECK(max_near(turn, a.boundaries, 60) < 1.5 * clip_turn + 5);
  CHECK(max_near(vel, a.boundaries, 60) < 3 * clip_vel + 0.05);
  // These clips move their roots far slower than their own p99 at every boundary, so blend_fit
  // keeps every crossfade 0.25 s long: the same motion as without it.
  AssemblyOptions full = o;
  full.blend_fit = false;
  full.blend_by_beats = false;
  const SkeletalAssembly fa = assemble_skeleton_motion(ph, duration, lib, full);
  CHECK(fa.crossfade_middles == a.crossfade_middles);
  CHECK(fa.motion.root_translation == a.motion.root_translation);
  // Without alignment each clip starts where it was stored: jumps of tens of centimetres.
  AssemblyOptions raw = o;
  raw.align_roots = false;
  const SkeletalAssembly u = assemble_skeleton_motion(ph, duration, lib, raw);
  CHECK(max_near(root_speeds(u.motion), u.boundaries, 60) > 5 * clip_root);
  // The coco13 positions are what assemble_motion gives for this library.
  const Motion m = assemble_motion(ph, duration, lib, o);
  CHECK(m.positions == a.positions.positions);
  CHECK(m.joints == kCoco13Joints);
  // In place: no floor-plane travel, the rest unchanged.
  AssemblyOptions ip = o;
  ip.in_place = true;
  const SkeletalAssembly p = assemble_skeleton_motion(ph, duration, lib, ip);
  for (int f = 0; f < p.motion.frames; ++f) {
    REQUIRE(p.motion.root_translation[f * 3] == 0);
    REQUIRE(p.motion.root_translation[f * 3 + 2] == 0);
    REQUIRE(p.motion.root_translation[f * 3 + 1] == a.motion.root_translation[f * 3 + 1]);
  }
  CHECK(p.motion.rotations == a.motion.rotations);
}

TEST_CASE("assembly: blend_by_beats picks the crossfade that keeps the stops on the music beats") {
  const DanceLibrary lib = DanceLibrary::load(make_library("bybeats"));
  // Phrases two beats shorter than their dances: the outgoing clip plays on past each hand-over,
  // so the crossfade (which the incoming clip's short padding pushes after it) can be long.
  std::vector<PhraseChoice> ph = alternate(lib, 6, 0.48);
  double t0 = ph.front().beats.front();
  for (PhraseChoice& p : ph) {
    p.beats.resize(p.beats.size() - 2);
    const double shift = p.beats.front() - t0;
    for (double& b : p.beats) b -= shift;
    p.end = p.beats.back() + 0.48;
    t0 = p.end;
  }
  const double duration = ph.back().end + 0.5;
  std::vector<double> music;
  for (const PhraseChoice& p : ph) music.insert(music.end(), p.beats.begin(), p.beats.end());
  AssemblyOptions off;
  off.fps = 60;
  off.blend_seconds = 1;  // a crossfade over two beats smears the outgoing clip's stops
  off.blend_fit = false;
  off.blend_by_beats = false;
  AssemblyOptions on = off;
  on.blend_by_beats = true;
  const SkeletalAssembly a = assemble_skeleton_motion(ph, duration, lib, off);
  const SkeletalAssembly b = assemble_skeleton_motion(ph, duration, lib, on);
  auto hits = [&](const SkeletalAssembly& s) {
    const std::vector<float> p2 = project_2d(s.positions);
    return beat_metrics(detect_dance_beats(p2.data(), s.positions.frames, kCoco13Joints, 60, DanceBeatConfig{}), music);
  };
  const BeatMetrics ma = hits(a), mb = hits(b);
  REQUIRE(b.crossfade_middles.size() == a.crossfade_middles.size());
  int moved = 0;
  for (size_t i = 0; i < b.crossfade_middles.size(); ++i) moved += b.crossfade_middles[i] != a.crossfade_middles[i];
  // The full 1 s window smears stops at every boundary here: a shorter one is chosen, and the
  // assembly as a whole has more stops on the music beats.
  CHECK(moved > 0);
  CHECK(std::lround(mb.beat_hit_rate * mb.dance_beats) > std::lround(ma.beat_hit_rate * ma.dance_beats));
}

TEST_CASE("assembly: a pickup dances the dance's last beats into its first one") {
  const DanceLibrary lib = DanceLibrary::load(make_library("pickup"));
  const DancePhrase& d = lib.phrase(0);
  const int n = d.beats;
  REQUIRE(n >= 2);
  PhraseChoice p;
  p.dance = 0;
  const double period = 0.5;
  for (int b = 0; b <= n; ++b) p.beats.push_back(0.5 + b * period);  // one pickup beat, then the dance
  p.end = p.beats.back() + period;
  p.pickup = 1;
  AssemblyOptions o;
  o.fps = 60;
  const double duration = p.end + 0.5;
  const SkeletalAssembly a = assemble_skeleton_motion({p}, duration, lib, o);
  // The pickup hands over to the dance's first beat on the downbeat, like a phrase boundary.
  REQUIRE(a.boundaries.size() == 1);
  CHECK(a.boundaries[0] == doctest::Approx(1.0));
  // On the pickup beat (frame 30, before the crossfade) the front view is the dance's last beat.
  const int J = lib.rig().joints();
  SkeletonMotion one;
  one.frames = 1;
  one.root_translation.resize(3);
  one.rotations.resize(size_t(J) * 4);
  sample_pose(d.motion, J, d.beat_times[n - 1], one.root_translation.data(), one.rotations.data());
  const std::vector<float> want = coco13_positions(lib.rig(), lib.coco13_joints(), forward_kinematics(lib.rig(), one), 1);
  for (int k = 0; k < kCoco13Joints * 3; ++k) CHECK(a.positions.positions[size_t(30) * kCoco13Joints * 3 + k] == doctest::Approx(want[k]).epsilon(1e-4));
  // Danced, not held: the walk travels over the pickup beat (0.3 m/s, time-warped a little).
  const float* r30 = &a.motion.root_translation[size_t(30) * 3];
  const float* r45 = &a.motion.root_translation[size_t(45) * 3];
  CHECK(std::hypot(r45[0] - r30[0], r45[2] - r30[2]) > 0.05);
  // A pickup not shorter than the dance is held: the dance starts on the downbeat, no boundary.
  PhraseChoice longer = p;
  longer.beats.clear();
  for (int b = 0; b < 2 * n; ++b) longer.beats.push_back(0.5 + b * period);
  longer.end = longer.beats.back() + period;
  longer.pickup = n;
  const SkeletalAssembly h = assemble_skeleton_motion({longer}, longer.end + 0.5, lib, o);
  REQUIRE(h.boundaries.size() == 0);
  const std::vector<double> b = assembly_boundaries({longer}, lib, o);
  CHECK(b.empty());
  p.pickup = static_cast<int>(p.beats.size());
  CHECK_THROWS_WITH_AS(assemble_skeleton_motion({p}, duration, lib, o), doctest::Contains("has a pickup of"), Error);
}

TEST_CASE("motion metrics: root speed, velocity jump, turn rate and foot skate on known motion") {
  m2d_test::BvhTake t;
  t.seconds = 2;
  t.travel_z = 40;  // the feet are planted on the root: they slide at 0.4 m/s on the floor
  t.knees = 0;
  const BvhClip c = parse_bvh(m2d_test::humanoid_bvh(t), "skate.bvh");
  const std::vector<int> coco = find_coco13_joints(c.skeleton);
  const std::vector<float> fk = forward_kinematics(c.skeleton, c.motion);
  for (double v : root_speeds(c.motion)) REQUIRE(v == doctest::Approx(0.4).epsilon(1e-3));
  const FootSkate s = foot_skate(c.skeleton, coco, fk, c.motion.frames, c.motion.fps);
  CHECK(s.contact_frames > 0);
  CHECK(s.mean_speed == doctest::Approx(0.4).epsilon(0.1));
  CHECK(s.skating_share > 0.9);
  t.travel_z = 0;
  const BvhClip still = parse_bvh(m2d_test::humanoid_bvh(t), "still.bvh");
  const FootSkate s0 = foot_skate(still.skeleton, coco, forward_kinematics(still.skeleton, still.motion), still.motion.frames,
                                  still.motion.fps);
  CHECK(s0.contact_frames > 0);
  CHECK(s0.skating_share < 0.1);
  CHECK(combine({s, s0}).contact_frames == s.contact_frames + s0.contact_frames);
  // A jump of 10 cm in one frame: the velocity jump there is 0.1 m * fps (every joint moves).
  SkeletonMotion j = still.motion;
  for (int f = 60; f < j.frames; ++f) j.root_translation[f * 3] += 0.1f;
  const std::vector<double> vj = velocity_jumps(forward_kinematics(still.skeleton, j), j.frames, still.skeleton.joints(), j.fps);
  CHECK(vj[58] == doctest::Approx(0.1 * 120).epsilon(0.02));  // frame 59: p(60) - 2 p(59) + p(58)
  // A constant turn of 90 deg/s.
  t.yaw_rate = 90;
  const BvhClip turn = parse_bvh(m2d_test::humanoid_bvh(t), "turn.bvh");
  for (double v : turn_rates(forward_kinematics(turn.skeleton, turn.motion), turn.motion.frames, turn.skeleton.joints(),
                             coco[7], coco[8], turn.motion.fps))
    REQUIRE(v == doctest::Approx(90).epsilon(1e-3));
  const Spread sp = spread({1, 2, 3, 4, 5});
  CHECK(sp.p50 == 3);
  CHECK(sp.max == 5);
  CHECK(sp.p99 == doctest::Approx(4.96));
}

TEST_CASE("m2d-library: import, check and info round trip; a broken BVH changes nothing") {
  const std::string dir = m2d_test::temp_dir("tool");
  const std::string tool = std::string(M2D_BIN_DIR) + "/m2d-library";
  m2d_test::BvhTake t;
  write_file_atomic(dir + "/dance.bvh.gz", m2d_test::gzip_bytes(m2d_test::humanoid_bvh(t)));
  const std::string lib = dir + "/lib";
  Ran r = run(tool + " import " + lib + " " + dir + "/dance.bvh.gz --style test --bvh-scale 0.01 --name 'a test'");
  CAPTURE(r.out);
  REQUIRE(r.rc == 0);
  const DanceLibrary l = DanceLibrary::load(lib);
  CHECK(l.size() >= 2);
  CHECK(l.phrase(0).id == "dance-00");
  CHECK(l.phrase(0).name == "a test #1");
  // The detector found the arm swing's beats: every 0.5 s, as the take was made.
  for (const DancePhrase& p : l.phrases())
    for (size_t i = 1; i < p.beat_times.size(); ++i) CHECK(p.beat_times[i] - p.beat_times[i - 1] == doctest::Approx(0.5).epsilon(0.08));
  r = run(tool + " check " + lib);
  CHECK(r.rc == 0);
  const nlohmann::json check = nlohmann::json::parse(r.out);
  CHECK(check["ok"] == true);
  CHECK(check["phrases"] == l.size());
  r = run(tool + " info " + lib);
  CHECK(r.rc == 0);
  const nlohmann::json info = nlohmann::json::parse(r.out);
  CHECK(info["version"] == 2);
  CHECK(info["coco13"]["left_ankle"] == "LeftFoot");
  // A second take with the same id is refused; a broken take is refused with file and line;
  // either way the library is unchanged and no temporary folder is left.
  const std::string before = read_file(lib + "/library.json");
  r = run(tool + " import " + lib + " " + dir + "/dance.bvh.gz --style test");
  CHECK(r.rc == 2);
  CHECK(r.out.find("already has phrases of take id 'dance'") != std::string::npos);
  std::string text = m2d_test::humanoid_bvh(t);
  text.replace(text.find("MOTION"), 6, "NOTION");
  write_file_atomic(dir + "/broken.bvh", text);
  r = run(tool + " import " + lib + " " + dir + "/broken.bvh --style test");
  CHECK(r.rc == 3);
  CHECK(r.out.find("broken.bvh:") != std::string::npos);
  CHECK(read_file(lib + "/library.json") == before);
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) entries += e.is_directory();
  CHECK(entries == 1);
  r = run(tool + " import " + dir + "/new " + dir + "/broken.bvh --style test");
  CHECK(r.rc == 3);
  CHECK(!std::filesystem::exists(dir + "/new"));
  r = run(tool + " check " + dir + "/missing");
  CHECK(r.rc == 4);
}
