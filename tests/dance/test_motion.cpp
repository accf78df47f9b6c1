#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/beat_detect.h"
#include "dance/motion.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

// Music at 100 BPM (0.6 s), dances recorded at 0.5 s and 0.4 s per beat: only time-warping
// puts the dance's stops on the music's beats.
struct Fixture {
  DanceLibrary lib = DanceLibrary::load(m2d_test::write_library("motion", {{"a", "x", 4, 0.5}, {"b", "y", 8, 0.4}}));
  std::vector<double> music;
  std::vector<PhraseChoice> phrases;
  double duration = 0;
  Fixture() {
    for (int i = 0; i < 24; ++i) music.push_back(1.0 + 0.6 * i);
    // 6 beats on dance a (repeats it: 4 + 2), 10 on b (8 + a cut 2), 8 on a.
    int at = 0;
    for (auto [len, dance] : {std::pair{6, 0}, {10, 1}, {8, 0}}) {
      PhraseChoice p;
      p.beats.assign(music.begin() + at, music.begin() + at + len);
      at += len;
      p.end = at < 24 ? music[at] : music.back() + 0.6;
      p.dance = dance;
      phrases.push_back(p);
    }
    duration = music.back() + 1.5;
  }
};

}  // namespace

TEST_CASE("motion: time-warped clips put the dance beats on the music beats") {
  Fixture fx;
  AssemblyOptions o;
  o.fps = 60;
  const Motion m = assemble_motion(fx.phrases, fx.duration, fx.lib, o);
  CHECK(m.joints == 13);
  CHECK(m.frames == static_cast<int>(std::ceil(fx.duration * 60)));
  const std::vector<float> s = project_2d(m);
  const auto beats = detect_dance_beats(s.data(), m.frames, 13, m.fps, DanceBeatConfig{});
  const BeatMetrics warped = beat_metrics(beats, fx.music);
  CAPTURE(beats.size());
  CHECK(warped.beat_hit_rate > 0.9);
  CHECK(warped.beat_coverage > 0.8);

  o.time_warp = false;
  const Motion plain = assemble_motion(fx.phrases, fx.duration, fx.lib, o);
  const std::vector<float> s2 = project_2d(plain);
  const BeatMetrics unwarped = beat_metrics(detect_dance_beats(s2.data(), plain.frames, 13, plain.fps, DanceBeatConfig{}), fx.music);
  CHECK(unwarped.beat_hit_rate < warped.beat_hit_rate - 0.2);
  CHECK(unwarped.beat_align_score < warped.beat_align_score);
}

TEST_CASE("motion: the blend has no jumps, holds the ends, and rejects bad choices") {
  Fixture fx;
  AssemblyOptions o;
  o.fps = 60;
  const Motion m = assemble_motion(fx.phrases, fx.duration, fx.lib, o);
  float worst = 0;
  for (int f = 1; f < m.frames; ++f)
    for (int k = 0; k < 39; ++k)
      worst = std::max(worst, std::fabs(m.positions[f * 39 + k] - m.positions[(f - 1) * 39 + k]));
  CHECK(worst < 0.05f);  // per frame at 60 fps, in body heights: no teleports
  // Before the first beat the pose rests: frames 0 and 30 (0.5 s) are identical.
  for (int k = 0; k < 39; ++k) CHECK(m.positions[k] == doctest::Approx(m.positions[30 * 39 + k]));

  auto bad = fx.phrases;
  bad[1].dance = 7;
  CHECK_THROWS_WITH(assemble_motion(bad, fx.duration, fx.lib, o), doctest::Contains("names dance 7"));
  o.fps = 0;
  CHECK_THROWS_AS(assemble_motion(fx.phrases, fx.duration, fx.lib, o), Error);
}

TEST_CASE("motion: the crossfade ends at the hand-over, so the incoming clip's first beat plays unblended") {
  Fixture fx;
  AssemblyOptions o;
  o.fps = 60;
  const Motion m = assemble_motion(fx.phrases, fx.duration, fx.lib, o);
  AssemblyOptions cut = o;
  cut.blend_seconds = 0;
  const Motion hard = assemble_motion(fx.phrases, fx.duration, fx.lib, cut);
  const std::vector<double> hand_overs = assembly_boundaries(fx.phrases, fx.lib, o);
  REQUIRE(hand_overs.size() == 5);  // a4 a2 | b8 b2 | a4 a4: repeats and cuts hand over too
  auto same_frame = [&](const Motion& x, int f) {
    for (int k = 0; k < 39; ++k)
      if (x.positions[f * 39 + k] != hard.positions[f * 39 + k]) return false;
    return true;
  };
  // Blended frames: only in the blend_seconds before a hand-over; elsewhere, the boundary frame
  // included, the motion is exactly the hard cut's (one clip alone).
  int blended = 0;
  for (int f = 0; f < m.frames; ++f) {
    const double t = f / 60.0;
    bool in_fade = false;
    for (double b : hand_overs) in_fade = in_fade || (t > b - o.blend_seconds + 1e-9 && t < b - 1e-9);
    CAPTURE(t);
    if (!in_fade) CHECK(same_frame(m, f));
    blended += in_fade && !same_frame(m, f);
  }
  CHECK(blended > 0);
  // The dance stops on every hand-over's music beat.
  const std::vector<float> s = project_2d(m);
  const auto beats = detect_dance_beats(s.data(), m.frames, 13, m.fps, DanceBeatConfig{});
  for (double b : hand_overs) {
    CAPTURE(b);
    CHECK(std::any_of(beats.begin(), beats.end(), [&](double t) { return std::fabs(t - b) <= 0.1; }));
  }
  // blend_after = 0.5 centres it (the earlier placement): the frames after a hand-over blend too.
  AssemblyOptions centred = o;
  centred.blend_after = 0.5f;
  const Motion mc = assemble_motion(fx.phrases, fx.duration, fx.lib, centred);
  int after = 0;
  for (double b : hand_overs)
    for (int f = static_cast<int>(std::ceil(b * 60)); f < b * 60 + 0.5 * o.blend_seconds * 60 - 1; ++f) after += !same_frame(mc, f);
  CHECK(after > 0);
  centred.blend_after = 1.5f;
  CHECK_THROWS_WITH(assemble_motion(fx.phrases, fx.duration, fx.lib, centred), doctest::Contains("blend_after"));
}

TEST_CASE("motion: NPY and BVH outputs") {
  Fixture fx;
  const Motion m = assemble_motion(fx.phrases, fx.duration, fx.lib, AssemblyOptions{});
  const std::string dir = m2d_test::temp_dir("motion_out");
  write_motion_npy(dir + "/m.npy", m);
  write_motion_2d_npy(dir + "/m2.npy", m);
  const NpyArray a = npy_read(dir + "/m.npy");
  CHECK(a.shape == std::vector<int64_t>{m.frames, 13, 3});
  int frames = 0, joints = 0;
  const std::vector<float> p2 = read_motion_2d(dir + "/m.npy", &frames, &joints);
  CHECK(p2 == project_2d(m));
  CHECK(read_motion_2d(dir + "/m2.npy", &frames, &joints) == p2);

  write_motion_bvh(dir + "/m.bvh", m, fx.lib);
  std::istringstream in(read_file(dir + "/m.bvh"));
  std::string line;
  int joints_seen = 0, channels = 0;
  while (std::getline(in, line) && line != "MOTION") {
    joints_seen += line.find("JOINT ") != std::string::npos;
    if (line.find("CHANNELS 3") != std::string::npos) channels += 3;
  }
  CHECK(joints_seen == 13);
  CHECK(channels == 14 * 3);
  std::getline(in, line);
  CHECK(line == "Frames: " + std::to_string(m.frames));
  std::getline(in, line);
  std::getline(in, line);
  std::istringstream first(line);
  // Root = the hip midpoint; the left hip's channel = its offset from it.
  std::vector<double> v((std::istream_iterator<double>(first)), std::istream_iterator<double>());
  CHECK(v.size() == 42);
  CHECK(v[0] == doctest::Approx(50 * (m.positions[7 * 3] + m.positions[8 * 3])).epsilon(1e-3));
}
