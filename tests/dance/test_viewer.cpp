// The 3D viewer page: its data, and in headless Chromium (three.js running for real) that the
// figure moves, follows m2d's forward kinematics, counts the beats, and that re-picking a
// phrase's alternative re-renders that phrase, and only it, with the alternative's clip.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <regex>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/viewer.h"
#include "humanoid.h"
#include "test_helpers.h"

using namespace m2d;
using nlohmann::json;

namespace {

// Two phrases of 5 beats (0.5 s apart) on a 6 s song; both dance "a"; "b" is the alternative.
// Clip "a": 30 fps, beats every 0.5 s from 0.5 s; clip "b": 60 fps (thinned to 30 by the
// page), beats every 0.4 s from 0.2 s. Every beat falls on a frame.
ViewerScene scene() {
  ViewerScene s;
  s.skeleton = m2d_test::humanoid();
  s.motion = m2d_test::humanoid_motion(s.skeleton, 180, 30);
  Choreography& c = s.choreography;
  c.source = "song.wav";
  c.song = "viewer </script><!-- <test>";  // a hostile name must not break the page
  c.model.id = "test";
  c.sample_rate = 22050;
  c.duration = 6;
  c.tempo = 120;
  for (int i = 0; i < 10; ++i) c.beats.push_back(0.5 + 0.5 * i);
  for (int p = 0; p < 2; ++p) {
    ChoreographyPhrase q;
    q.beats.assign(c.beats.begin() + 5 * p, c.beats.begin() + 5 * p + 5);
    q.start = p == 0 ? 0.0 : q.beats.front();
    q.end = q.beats.back() + 0.5;
    q.dance_index = 0;
    q.dance_id = "a";
    q.dance_name = "dance a";
    q.dance_beats = 4;
    q.probability = 0.6f;
    q.alternatives = {{"a", "dance a", 0.6f}, {"b", "dance b", 0.4f}};
    c.phrases.push_back(q);
  }
  s.clips.push_back({"a", m2d_test::humanoid_motion(s.skeleton, 90, 30, 1.0f), {0.5, 1.0, 1.5, 2.0, 2.5}});
  s.clips.push_back({"b", m2d_test::humanoid_motion(s.skeleton, 120, 60, 2.5f), {0.2, 0.6, 1.0, 1.4, 1.8}});
  return s;
}

// Largest coordinate difference between a page pose ([J][3]) and frame f of `fk`, both taken
// relative to their root when `relative`.
double pose_error(const json& pose, const std::vector<float>& fk, int f, int J, bool relative) {
  double worst = 0;
  for (int j = 0; j < J; ++j)
    for (int k = 0; k < 3; ++k) {
      double a = pose[j][k].get<double>(), b = fk[(size_t(f) * J + j) * 3 + k];
      if (relative) a -= pose[0][k].get<double>(), b -= fk[size_t(f) * J * 3 + k];
      worst = std::max(worst, std::fabs(a - b));
    }
  return worst;
}

}  // namespace

TEST_CASE("viewer: one page with three.js, the scene data and its licence; bad clips refused") {
  ViewerScene s = scene();
  ViewerInput in;
  in.embed_audio = false;
  in.audio_href = "song.ogg";
  const std::string html = render_viewer_3d_html(s, in);
  CHECK(html.find("three.js authors") != std::string::npos);    // the licence notice
  CHECK(html.find("WebGLRenderer") != std::string::npos);       // three.js itself, inlined
  CHECK(html.find("@@M2D_") == std::string::npos);              // every token filled
  const std::string marker = "<script id=\"m2d-data\" type=\"application/json\">";
  const size_t at = html.find(marker) + marker.size();
  const json data = json::parse(html.substr(at, html.find("</script>", at) - at));
  CHECK(data["clips"]["b"]["fps"] == 30);     // 60 fps thinned to the page's 30
  CHECK(data["clips"]["b"]["frames"] == 60);
  CHECK(data["motion"]["frames"] == 180);
  CHECK(data["song"] == "viewer </script><!-- <test>");
  CHECK(data["audio"] == "song.ogg");
  // int16 rotations: 180 frames x 31 joints x 4 x 2 bytes, base64
  CHECK(data["motion"]["rot"].get<std::string>().size() == (180 * 31 * 4 * 2 + 2) / 3 * 4);

  ViewerScene bad = scene();
  bad.clips[1].beat_times = {0.2, 0.1};
  CHECK_THROWS_WITH_AS(render_viewer_3d_html(bad, in), doctest::Contains("clip 'b': beat time 1"), Error);
  bad = scene();
  bad.clips[0].motion.rotations[5] = NAN;
  CHECK_THROWS_WITH_AS(render_viewer_3d_html(bad, in), doctest::Contains("viewer: clip 'a': frame 0, joint 'LHipJoint'"), Error);
}

TEST_CASE("viewer: in headless Chromium the mannequin dances, counts, and a re-pick re-renders its phrase") {
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) {
    MESSAGE("skipped: chromium not installed (scripts/install-deps.sh installs it)");
    return;
  }
  const ViewerScene s = scene();
  const int J = s.skeleton.joints();
  ViewerInput in;
  in.embed_audio = false;
  std::string html = render_viewer_3d_html(s, in);
  // The test's own script drives the page's hook (window.m2dViewer) and the real alternative
  // button, and leaves the answers in the DOM for --dump-dom.
  const std::string probe = R"JS(<script>
window.addEventListener("load", () => {
  const V = window.m2dViewer, r = {};
  r.t0 = V.poseAt(0); r.t1 = V.poseAt(1.0); r.t2 = V.poseAt(2.0);
  r.p1before = V.poseAt(4.0);
  r.counts = [0.2, 0.5, 0.7, 2.6, 3.1, 4.0].map(t => V.countAt(t));
  document.querySelector("#phrase-1 .alt:not(.chosen)").click();
  r.p1after = V.poseAt(4.0); r.p1start = V.poseAt(3.0); r.t1after = V.poseAt(1.0);
  r.edge = [2.8, 3.0, 3.25].map(t => V.poseAt(t));
  r.edited = V.choreography.phrases.map(p => [p.dance_id, !!p.edited]);
  const pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(r);
  document.body.appendChild(pre);
});
</script>)JS";
  html.insert(html.rfind("</body>"), probe);
  const std::string dir = m2d_test::temp_dir("viewer3d");
  write_file_atomic(dir + "/v.html", html);
  const int rc = std::system(("timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-background-networking "
                              "--disable-component-update --disable-sync --no-first-run --mute-audio --enable-unsafe-swiftshader "
                              "--virtual-time-budget=300 --user-data-dir=" + dir + "/profile --dump-dom file://" + dir +
                              "/v.html > " + dir + "/dom.html 2>/dev/null").c_str());
  CAPTURE(rc);
  const std::string dom = read_file(dir + "/dom.html");
  REQUIRE(!dom.empty());
  std::smatch m;
  REQUIRE(std::regex_search(dom, m, std::regex("<pre id=\"probe\">([^<]*)</pre>")));
  const json r = json::parse(m[1].str());
  REQUIRE(std::regex_search(dom, m, std::regex("data-webgl=\"(\\w+)\"")));
  MESSAGE("WebGL in headless Chromium: " << m[1].str());
  REQUIRE(std::regex_search(dom, m, std::regex("data-frames-drawn=\"(\\d+)\"")));
  CHECK(std::stoi(m[1]) > 2);

  // The assembled motion, as three.js poses the bones, is m2d's forward kinematics (int16
  // rotations: well under a millimetre).
  const std::vector<float> fk = forward_kinematics(s.skeleton, s.motion);
  CHECK(pose_error(r["t0"], fk, 0, J, false) < 1e-3);
  CHECK(pose_error(r["t1"], fk, 30, J, false) < 1e-3);
  CHECK(pose_error(r["t2"], fk, 60, J, false) < 1e-3);
  CHECK(pose_error(r["t1"], fk, 0, J, true) > 0.05);  // the figure moves
  CHECK(r["counts"] == json::parse("[null, 1, 1, 5, 1, 3]"));

  // Phrase 1 re-picked to "b": at 4.0 s (its beat 2) clip b is at its beat 2, 1.0 s = frame 60
  // of the 60 fps clip, turned about y by the heading difference between the assembled root at
  // 3.0 s (frame 90) and clip b's at its first beat (0.2 s, frame 12), and moved to start from
  // where the assembled dancer stood at 3.0 s.
  const std::vector<float> fkb = forward_kinematics(s.skeleton, s.clips[1].motion);
  CHECK(pose_error(r["p1before"], fk, 120, J, false) < 1e-3);
  auto heading = [&](const SkeletonMotion& mo, int f) {
    const float* q = mo.rotation(f, 0, J);
    const Vec3 front = quat_rotate({q[0], q[1], q[2], q[3]}, {0, 0, 1});
    return std::atan2(front[0], front[2]);
  };
  const Quat turn = quat_from_axis_angle({0, 1, 0}, heading(s.motion, 90) - heading(s.clips[1].motion, 12));
  const float* rb = s.clips[1].motion.root_translation.data();
  const float* ra = s.motion.root_translation.data();
  // Clip b's frame f (60 fps) as the page places it: turned, its root path from ra[90].
  auto placed = [&](int f) {
    const Vec3 step = quat_rotate(turn, {rb[f * 3] - rb[12 * 3], 0, rb[f * 3 + 2] - rb[12 * 3 + 2]});
    const Vec3 root = {ra[90 * 3] + step[0], rb[f * 3 + 1], ra[90 * 3 + 2] + step[2]};
    std::vector<float> out(size_t(J) * 3);
    for (int j = 0; j < J; ++j) {
      const float* p = &fkb[(size_t(f) * J + j) * 3];
      const Vec3 rel = quat_rotate(turn, {p[0] - rb[f * 3], p[1] - rb[f * 3 + 1], p[2] - rb[f * 3 + 2]});
      for (int k = 0; k < 3; ++k) out[j * 3 + k] = root[k] + rel[k];
    }
    return out;
  };
  CHECK(pose_error(r["p1after"], placed(60), 0, J, false) < 1e-3);
  CHECK(pose_error(r["p1after"], fk, 120, J, true) > 0.05);  // the re-pick changed the pose
  CHECK(r["p1start"][0][0].get<double>() == doctest::Approx(ra[90 * 3]).epsilon(1e-4));  // it starts where the dancer stood
  CHECK(r["p1start"][0][2].get<double>() == doctest::Approx(ra[90 * 3 + 2]).epsilon(1e-4));
  // Around the boundary at 3.0 s the two dances crossfade over 0.2 s: before it the assembled
  // dance, after it clip b (3.25 s: its 0.4 s, frame 24), on it each joint halfway (slerp).
  const json& edge = r["edge"];
  CHECK(pose_error(edge[0], fk, 84, J, false) < 1e-3);
  CHECK(pose_error(edge[2], placed(24), 0, J, false) < 1e-3);
  SkeletonMotion half;
  half.fps = 30;
  half.frames = 1;
  half.root_translation = {ra[90 * 3], ra[90 * 3 + 1] + 0.5f * (rb[12 * 3 + 1] - ra[90 * 3 + 1]), ra[90 * 3 + 2]};
  for (int j = 0; j < J; ++j) {
    const float* qa = s.motion.rotation(90, j, J);
    const float* qb = s.clips[1].motion.rotation(12, j, J);
    Quat b = {qb[0], qb[1], qb[2], qb[3]};
    if (j == 0) b = quat_multiply(turn, b);
    const Quat q = quat_slerp({qa[0], qa[1], qa[2], qa[3]}, b, 0.5f);
    half.rotations.insert(half.rotations.end(), q.begin(), q.end());
  }
  const double mid = pose_error(edge[1], forward_kinematics(s.skeleton, half), 0, J, false);
  CAPTURE(mid);
  CHECK(mid < 1e-3);
  CHECK(pose_error(r["t1after"], fk, 30, J, false) < 1e-3);  // phrase 0 is untouched
  CHECK(r["edited"] == json::parse(R"([["a", false], ["b", true]])"));
}
