// The BVH writer: Euler conversion, the file's structure, a read-back that reproduces forward
// kinematics, and refusal of bad motion with nothing written.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <sstream>

#include "common/error.h"
#include "dance/bvh_write.h"
#include "humanoid.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

// Just enough of a BVH reader for the writer's own output: names, parents, offsets, channel
// counts, and the motion, turned back into a SkeletonMotion (rotations from the Euler angles).
struct ReadBack {
  Skeleton skeleton;
  std::vector<int> channels;
  int end_sites = 0, frames = 0;
  double frame_time = 0;
  std::vector<double> values;
};

ReadBack read_back(const std::string& text) {
  ReadBack r;
  std::istringstream in(text);
  std::string tok;
  std::vector<int> stack;
  bool in_end_site = false;
  while (in >> tok && tok != "MOTION") {
    if (tok == "ROOT" || tok == "JOINT") {
      std::string name;
      in >> name;
      r.skeleton.names.push_back(name);
      r.skeleton.parents.push_back(stack.empty() ? -1 : stack.back());
      r.skeleton.offsets.push_back({0, 0, 0});
      stack.push_back(static_cast<int>(r.skeleton.names.size()) - 1);
    } else if (tok == "End") {
      in >> tok;  // "Site"
      in_end_site = true;
      ++r.end_sites;
    } else if (tok == "OFFSET") {
      Vec3 o;
      in >> o[0] >> o[1] >> o[2];
      if (!in_end_site) r.skeleton.offsets.back() = o;
    } else if (tok == "CHANNELS") {
      int n;
      in >> n;
      r.channels.push_back(n);
      for (int k = 0; k < n; ++k) in >> tok;
    } else if (tok == "}") {
      if (in_end_site) in_end_site = false;
      else stack.pop_back();
    }
  }
  in >> tok >> r.frames >> tok >> tok >> r.frame_time;
  double v;
  while (in >> v) r.values.push_back(v);
  return r;
}

SkeletonMotion motion_from(const ReadBack& r) {
  const int J = r.skeleton.joints();
  SkeletonMotion m;
  m.fps = static_cast<float>(1 / r.frame_time);
  m.frames = r.frames;
  m.rotations.resize(static_cast<size_t>(r.frames) * J * 4);
  size_t i = 0;
  for (int f = 0; f < r.frames; ++f) {
    for (int k = 0; k < 3; ++k) m.root_translation.push_back(static_cast<float>(r.values[i++]));
    for (int j = 0; j < J; ++j) {  // the reader numbers joints in file order
      Vec3 e;
      for (int k = 0; k < 3; ++k) e[k] = static_cast<float>(r.values[i++] * M_PI / 180);
      const Quat q = euler_zxy_to_quat(e);
      for (int k = 0; k < 4; ++k) m.rotations[(static_cast<size_t>(f) * J + j) * 4 + k] = q[k];
    }
  }
  return m;
}

double max_position_error(const Skeleton& a, const SkeletonMotion& ma, const Skeleton& b, const SkeletonMotion& mb) {
  const std::vector<float> pa = forward_kinematics(a, ma), pb = forward_kinematics(b, mb);
  double worst = 0;
  for (int f = 0; f < ma.frames; ++f)
    for (int j = 0; j < a.joints(); ++j) {
      const int jb = b.find(a.names[j]);
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, std::fabs(double(pa[(static_cast<size_t>(f) * a.joints() + j) * 3 + k]) -
                                          pb[(static_cast<size_t>(f) * b.joints() + jb) * 3 + k]));
    }
  return worst;
}

}  // namespace

TEST_CASE("bvh: Z-X-Y Euler angles round-trip every rotation, gimbal lock included") {
  std::mt19937 rng(7);
  std::normal_distribution<float> g;
  std::vector<Quat> cases;
  for (int i = 0; i < 2000; ++i) cases.push_back(quat_normalize({g(rng), g(rng), g(rng), g(rng)}));
  for (float d : {0.f, 1e-7f, 1e-4f, -1e-4f})  // x = +-90 degrees and just beside it
    for (float s : {1.f, -1.f}) {
      cases.push_back(quat_multiply(quat_from_axis_angle({0, 0, 1}, 0.7f), quat_from_axis_angle({1, 0, 0}, s * float(M_PI / 2) + d)));
      cases.push_back(quat_multiply(quat_from_axis_angle({1, 0, 0}, s * float(M_PI / 2) + d), quat_from_axis_angle({0, 1, 0}, -1.2f)));
    }
  cases.push_back({0, 0, 0, 1});
  double worst = 0;
  for (const Quat& q : cases) {
    const Vec3 e = quat_to_euler_zxy(q);
    for (float v : e) REQUIRE(std::isfinite(v));
    const Quat back = euler_zxy_to_quat(e);
    const double dot = std::fabs(double(q[0]) * back[0] + double(q[1]) * back[1] + double(q[2]) * back[2] + double(q[3]) * back[3]);
    worst = std::max(worst, 1 - dot);
  }
  CAPTURE(worst);
  CHECK(worst < 1e-6);  // 1 - |cos(angle/2)| < 1e-6: under 0.2 degrees even at the lock
}

TEST_CASE("bvh: 6 root channels, 3 per joint, End Sites on leaves, and the motion reproduces forward kinematics") {
  const Skeleton s = m2d_test::humanoid();
  const SkeletonMotion m = m2d_test::humanoid_motion(s, 90, 30);
  const std::string text = skeleton_motion_to_bvh(s, m);
  CHECK(text.rfind("HIERARCHY\nROOT Hips\n", 0) == 0);
  CHECK(text.find("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation") != std::string::npos);
  CHECK(text.find("nan") == std::string::npos);
  CHECK(text.find("inf") == std::string::npos);
  CHECK(text.find("Frame Time: 0.03333333\n") != std::string::npos);
  const ReadBack r = read_back(text);
  REQUIRE(r.skeleton.joints() == s.joints());
  CHECK(r.channels.front() == 6);
  for (size_t j = 1; j < r.channels.size(); ++j) CHECK(r.channels[j] == 3);
  int leaves = 0;
  for (int j = 0; j < s.joints(); ++j)
    leaves += std::count(s.parents.begin(), s.parents.end(), j) == 0;
  CHECK(r.end_sites == leaves);
  CHECK(r.frames == 90);
  REQUIRE(r.values.size() == size_t(90) * (3 + 3 * s.joints()));
  for (int j = 0; j < s.joints(); ++j) {
    const int jb = r.skeleton.find(s.names[j]);
    REQUIRE(jb >= 0);
    CHECK(r.skeleton.offsets[jb] == s.offsets[j]);
    CHECK((s.parents[j] < 0 ? "" : s.names[s.parents[j]]) == (r.skeleton.parents[jb] < 0 ? "" : r.skeleton.names[r.skeleton.parents[jb]]));
  }
  const double err = max_position_error(s, m, r.skeleton, motion_from(r));
  CAPTURE(err);
  CHECK(err < 1e-4);  // 0.1 mm: six decimals of degrees and metres
}

TEST_CASE("bvh: Euler curves have no whole-turn jumps between frames") {
  const Skeleton s = m2d_test::humanoid();
  const SkeletonMotion m = m2d_test::humanoid_motion(s, 300, 30);
  const ReadBack r = read_back(skeleton_motion_to_bvh(s, m));
  const size_t width = 3 + 3 * s.joints();
  double worst = 0;
  for (int f = 1; f < r.frames; ++f)
    for (size_t c = 3; c < width; ++c) worst = std::max(worst, std::fabs(r.values[f * width + c] - r.values[(f - 1) * width + c]));
  CAPTURE(worst);
  // The gimbal-locked forearm may swap z and y quickly; nothing spins a whole turn.
  CHECK(worst < 180);
}

TEST_CASE("bvh: bad motion is refused with the frame and joint, and nothing is written") {
  const Skeleton s = m2d_test::humanoid();
  SkeletonMotion m = m2d_test::humanoid_motion(s, 10, 30);
  const std::string dir = m2d_test::temp_dir("bvh_bad");
  const std::string path = dir + "/out.bvh";
  auto refused = [&](const SkeletonMotion& bad, const std::string& expect) {
    try {
      write_skeleton_bvh(path, s, bad);
    } catch (const Error& e) {
      CAPTURE(e.what());
      CHECK(e.status() == Status::bad_argument);
      CHECK(std::string(e.what()).find(path) != std::string::npos);
      CHECK(std::string(e.what()).find(expect) != std::string::npos);
      CHECK(std::filesystem::is_empty(dir));
      return;
    }
    FAIL("accepted: " << expect);
  };
  SkeletonMotion nan_rot = m;
  nan_rot.rotations[(size_t(4) * s.joints() + 3) * 4 + 1] = std::nanf("");
  refused(nan_rot, "frame 4, joint 'LeftLeg': rotation is not finite");
  SkeletonMotion nan_root = m;
  nan_root.root_translation[7] = INFINITY;
  refused(nan_root, "frame 2: the root translation is not finite");
  SkeletonMotion zero = m;
  for (int k = 0; k < 4; ++k) zero.rotations[k] = 0;
  refused(zero, "frame 0, joint 'Hips': zero quaternion");
  SkeletonMotion short_arrays = m;
  short_arrays.rotations.pop_back();
  refused(short_arrays, "do not match 10 frames x 31 joints");
  SkeletonMotion bad_fps = m;
  bad_fps.fps = 0;
  refused(bad_fps, "fps 0");
  Skeleton broken = s;
  broken.parents[5] = 7;
  try {
    skeleton_motion_to_bvh(broken, m);
    FAIL("a child before its parent was accepted");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("LeftToeBase") != std::string::npos);
  }
}
