// The BVH reader: a generated humanoid against hand-computed forward kinematics, Euler orders,
// gzip, and every refusal with its file and line; truncations and bit flips fail cleanly.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/bvh_read.h"
#include "bvh_helpers.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

std::string error_of(const std::string& text, const std::string& name = "take.bvh") {
  try {
    parse_bvh(text, name);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

const char* kTwoJoints =
    "HIERARCHY\nROOT root\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition %s\n"
    "  JOINT arm\n  {\n    OFFSET 10 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    End Site\n    {\n      OFFSET 0 0 20\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n"
    "1 2 3 %s 0 0 0\n4 5 6 0 0 0 90 0 0\n";

std::string two_joints(const char* root_order, const char* root_values) {
  char buf[2048];
  std::snprintf(buf, sizeof buf, kTwoJoints, root_order, root_values);
  return buf;
}

}  // namespace

TEST_CASE("bvh: hierarchy, channels and forward kinematics of a small file") {
  const BvhClip c = parse_bvh(two_joints("Zrotation Xrotation Yrotation", "0 0 90"), "two.bvh");
  REQUIRE(c.skeleton.joints() == 3);
  CHECK(c.skeleton.names == std::vector<std::string>{"root", "arm", "arm_end"});
  CHECK(c.skeleton.parents == std::vector<int>{-1, 0, 1});
  CHECK(c.motion.frames == 2);
  CHECK(c.motion.fps == doctest::Approx(30).epsilon(1e-4));
  CHECK(c.root_channels.size() == 6);
  const std::vector<float> p = forward_kinematics(c.skeleton, c.motion);
  // Frame 0: root at (1,2,3) cm, turned 90 degrees about y: the arm's +x offset points to -z.
  CHECK(p[0] == doctest::Approx(0.01));
  CHECK(p[3 + 0] == doctest::Approx(0.01).epsilon(1e-4));
  CHECK(p[3 + 2] == doctest::Approx(0.03 - 0.10).epsilon(1e-4));
  // End Site: 20 cm along the arm's local +z, turned by the root's yaw to +x.
  CHECK(p[6 + 0] == doctest::Approx(0.01 + 0.20).epsilon(1e-4));
  // Frame 1: the arm's own Zrotation 90 turns the end site's +z offset not at all (z axis).
  CHECK(p[9 + 6 + 2] == doctest::Approx(0.06 + 0.20).epsilon(1e-4));
  // End Sites dropped on request.
  BvhReadOptions o;
  o.keep_end_sites = false;
  CHECK(parse_bvh(two_joints("Zrotation Xrotation Yrotation", "0 0 90"), "two.bvh", o).skeleton.joints() == 2);
}

TEST_CASE("bvh: the Euler order is the channel order") {
  // Zrotation 90 then Xrotation 90 (R = Rz Rx) differs from Xrotation then Zrotation.
  const int zx[2] = {2, 0}, xz[2] = {0, 2};
  const float deg[2] = {90, 90};
  const Vec3 v = {0, 1, 0};
  const Vec3 a = quat_rotate(quat_from_euler(zx, deg, 2), v);  // Rx: y -> z, then Rz: z stays
  const Vec3 b = quat_rotate(quat_from_euler(xz, deg, 2), v);  // Rz: y -> -x, then Rx: -x stays
  CHECK(a[2] == doctest::Approx(1).epsilon(1e-5));
  CHECK(b[0] == doctest::Approx(-1).epsilon(1e-5));
  // The same file read with the root's channels in another order.
  const BvhClip c1 = parse_bvh(two_joints("Zrotation Xrotation Yrotation", "90 90 0"), "a.bvh");
  const BvhClip c2 = parse_bvh(two_joints("Xrotation Zrotation Yrotation", "90 90 0"), "b.bvh");
  const float* q1 = c1.motion.rotation(0, 0, 3);
  const float* q2 = c2.motion.rotation(0, 0, 3);
  const Vec3 r1 = quat_rotate({q1[0], q1[1], q1[2], q1[3]}, v), r2 = quat_rotate({q2[0], q2[1], q2[2], q2[3]}, v);
  CHECK(r1[2] == doctest::Approx(1).epsilon(1e-5));
  CHECK(r2[0] == doctest::Approx(-1).epsilon(1e-5));
}

TEST_CASE("bvh: a generated humanoid, plain and gzip, with a scale") {
  m2d_test::BvhTake t;
  t.seconds = 2;
  const std::string text = m2d_test::humanoid_bvh(t);
  const std::string dir = m2d_test::temp_dir("bvh");
  write_file_atomic(dir + "/take.bvh", text);
  write_file_atomic(dir + "/take.bvh.gz", m2d_test::gzip_bytes(text));
  const BvhClip a = read_bvh(dir + "/take.bvh");
  const BvhClip b = read_bvh(dir + "/take.bvh.gz");
  CHECK(a.skeleton.joints() == m2d_test::kHumanoidJoints);
  CHECK(a.motion.frames == 241);
  CHECK(a.motion.rotations == b.motion.rotations);
  CHECK(a.skeleton.find("LeftFoot_end") >= 0);
  // Rest height: hips at 100 cm, the foot End Site on the floor.
  const std::vector<float> p = forward_kinematics(a.skeleton, a.motion);
  CHECK(p[a.skeleton.find("LeftFoot_end") * 3 + 1] == doctest::Approx(0).epsilon(1e-5));
  CHECK(p[1] == doctest::Approx(1.0));
  BvhReadOptions o;
  o.scale = kCmuMetresPerUnit;
  CHECK(read_bvh(dir + "/take.bvh", o).skeleton.offsets[1][0] == doctest::Approx(10 * 0.0254 / 0.45));
  // A broken gzip stream is an error naming the file.
  std::string gz = m2d_test::gzip_bytes(text);
  gz.resize(gz.size() / 2);
  write_file_atomic(dir + "/cut.bvh.gz", gz);
  CHECK_THROWS_WITH_AS(read_bvh(dir + "/cut.bvh.gz"), doctest::Contains("cut.bvh.gz"), Error);
}

TEST_CASE("bvh: bad files are refused with the file and the line") {
  const std::string good = two_joints("Zrotation Xrotation Yrotation", "0 0 90");
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    REQUIRE(at != std::string::npos);
    return s.replace(at, from.size(), to);
  };
  CHECK(error_of(good).empty());
  // Unbalanced braces, missing OFFSET, unknown channels, a second ROOT.
  CHECK(error_of(with("    End Site\n    {\n      OFFSET 0 0 20\n    }\n", "    End Site\n    {\n      OFFSET 0 0 20\n")) ==
        "take.bvh:2: unbalanced braces: the block of 'root' is not closed before MOTION");
  CHECK(error_of(with("}\nMOTION", "}\n}\nMOTION")) == "take.bvh:16: unbalanced '}': no block is open");
  CHECK(error_of(with("    OFFSET 10 0 0\n", "")) == "take.bvh:6: joint 'arm' has no OFFSET");
  CHECK(error_of(with("Zrotation Xrotation Yrotation\n", "Zrotation Xrotation Wrotation\n")) ==
        "take.bvh:5: unknown channel 'Wrotation' (expected X/Y/Z followed by position or rotation)");
  CHECK(error_of(with("MOTION", "ROOT b\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION")).find("take.bvh:16: a second ROOT") == 0);
  // MOTION section: missing, Frames, Frame Time, value counts, NaN, truncation.
  CHECK(error_of(good.substr(0, good.find("MOTION"))) == "take.bvh:15: no MOTION section (the file ends after the hierarchy)");
  CHECK(error_of(with("Frames: 2", "Frames: 0")) == "take.bvh:17: Frames: 0; a motion needs at least one frame");
  CHECK(error_of(with("Frames: 2", "Frames: two")) == "take.bvh:17: Frames: 'two' is not a frame count");
  CHECK(error_of(with("Frame Time: 0.0333333", "Frame Time: -1")) ==
        "take.bvh:18: Frame Time: '-1' is not a frame period in (0, 10] s");
  CHECK(error_of(with("4 5 6 0 0 0 90 0 0", "4 5 6 0 0 0 90 0")) ==
        "take.bvh:20: frame 1 has 8 values, the CHANNELS declare 9");
  CHECK(error_of(with("4 5 6 0 0 0 90 0 0", "4 5 nan 0 0 0 90 0 0")) == "take.bvh:20: value 3 is nan");
  CHECK(error_of(with("4 5 6 0 0 0 90 0 0", "4 5 inf 0 0 0 90 0 0")) == "take.bvh:20: value 3 is inf");
  CHECK(error_of(with("4 5 6 0 0 0 90 0 0\n", "")) == "take.bvh:19: the file ends after 1 of 2 frames (truncated?)");
  CHECK(error_of(with("4 5 6 0 0 0 90 0 0\n", "4 5 6 0 0 0 90 0 0\n1 1 1 1 1 1 1 1 1\n")) ==
        "take.bvh:21: more frame lines than 'Frames: 2'");
  CHECK(error_of(with("    OFFSET 10 0 0\n", "    OFFSET 10 x 0\n")) == "take.bvh:8: OFFSET: 'x' is not a number");
  // Translation on a non-root joint is valid BVH that m2d does not read.
  try {
    parse_bvh(with("    CHANNELS 3 Zrotation", "    CHANNELS 4 Xposition Zrotation"), "take.bvh");
    FAIL("accepted a position channel on a joint");
  } catch (const Error& e) {
    CHECK(e.status() == Status::unsupported);
  }
}

TEST_CASE("bvh: truncations and bit flips fail cleanly") {
  m2d_test::BvhTake t;
  t.seconds = 0.5;
  t.fps = 30;
  const std::string text = m2d_test::humanoid_bvh(t);
  int refused = 0, accepted = 0;
  const size_t step = std::getenv("M2D_SANITIZED") ? 97 : 13;
  for (size_t n = 0; n < text.size(); n += step) {
    try {
      parse_bvh(text.substr(0, n), "cut.bvh");
      ++accepted;
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("cut.bvh", 0) == 0);
      ++refused;
    }
  }
  CHECK(refused > 0);
  std::mt19937 rng(7);
  const int flips = std::getenv("M2D_SANITIZED") ? 100 : 600;
  for (int i = 0; i < flips; ++i) {
    std::string s = text;
    s[rng() % s.size()] ^= static_cast<char>(1 << (rng() % 8));
    try {
      const BvhClip c = parse_bvh(s, "flip.bvh");
      CHECK(c.skeleton.joints() > 0);
      for (float v : c.motion.rotations) REQUIRE(std::isfinite(v));
    } catch (const Error& e) {
      CHECK(std::string(e.what()).find("flip.bvh") == 0);
    }
  }
  std::string gz = m2d_test::gzip_bytes(text);
  const std::string dir = m2d_test::temp_dir("bvh_flip");
  for (int i = 0; i < 50; ++i) {
    std::string s = gz;
    s[10 + rng() % (s.size() - 10)] ^= static_cast<char>(1 << (rng() % 8));
    write_file_atomic(dir + "/f.bvh.gz", s);
    try {
      read_bvh(dir + "/f.bvh.gz");
    } catch (const Error& e) {
      CHECK(std::string(e.what()).find("f.bvh.gz") != std::string::npos);
    }
  }
  (void)accepted;
}
