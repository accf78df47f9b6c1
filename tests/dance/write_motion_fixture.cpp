// Writes the synthetic humanoid's motion (humanoid.h) for the real-client tests
// (tests/dance/clients/): <dir>/motion.bvh, <dir>/motion.glb through m2d's writers, and
// <dir>/motion.joints.npy, [frames, joints, 3] world positions from m2d's forward kinematics in
// the skeleton's joint order (the names of m2d-infer's outputs: <song>.bvh, .glb, .joints.npy),
// and <dir>/motion.html, the 3D viewer on it (phrases of 8 beats at 120 BPM, no audio).
//   write_motion_fixture DIR FRAMES FPS
//   write_motion_fixture DIR --from MOTION.json   a skeleton motion of your own: {"names": [...],
//     "parents": [...], "offsets": [[x,y,z]...], "fps": f, "root": [frames*3], "rotations":
//     [frames*joints*4]} (metres, y up, quaternions x y z w), e.g. a real motion-capture take
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/bvh_write.h"
#include "dance/gltf_write.h"
#include "dance/viewer.h"
#include "humanoid.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: write_motion_fixture DIR FRAMES FPS | DIR --from MOTION.json\n");
    return 2;
  }
  try {
    const std::string dir = argv[1];
    m2d::Skeleton s;
    m2d::SkeletonMotion m;
    if (std::string(argv[2]) == "--from") {
      const nlohmann::json j = nlohmann::json::parse(m2d::read_file(argv[3]));
      s.names = j.at("names").get<std::vector<std::string>>();
      s.parents = j.at("parents").get<std::vector<int>>();
      s.offsets = j.at("offsets").get<std::vector<m2d::Vec3>>();
      m.fps = j.at("fps").get<float>();
      m.root_translation = j.at("root").get<std::vector<float>>();
      m.rotations = j.at("rotations").get<std::vector<float>>();
      m.frames = static_cast<int>(m.root_translation.size() / 3);
    } else {
      s = m2d_test::humanoid();
      m = m2d_test::humanoid_motion(s, std::atoi(argv[2]), static_cast<float>(std::atof(argv[3])));
    }
    const int frames = m.frames;
    m2d::write_skeleton_bvh(dir + "/motion.bvh", s, m);
    m2d::write_skeleton_glb(dir + "/motion.glb", s, m);
    const std::vector<float> fk = m2d::forward_kinematics(s, m);
    m2d::npy_write_f32(dir + "/motion.joints.npy", fk.data(), {frames, s.joints(), 3});
    m2d::ViewerScene scene;
    scene.skeleton = s;
    scene.motion = m;
    m2d::Choreography& c = scene.choreography;
    c.song = c.source = "motion";
    c.model.id = "none";
    c.duration = frames / m.fps;
    c.tempo = 120;
    for (double t = 0; t < c.duration; t += 0.5) c.beats.push_back(t);
    for (size_t b = 0; b < c.beats.size(); b += 8) {
      m2d::ChoreographyPhrase p;
      p.beats.assign(c.beats.begin() + b, c.beats.begin() + std::min(b + 8, c.beats.size()));
      p.start = p.beats.front();
      p.end = std::min(c.duration, p.beats.back() + 0.5);
      p.dance_id = p.dance_name = "motion";
      p.dance_beats = 8;
      p.probability = 1;
      p.alternatives = {{"motion", "motion", 1}};
      c.phrases.push_back(p);
    }
    m2d::ViewerInput audio;
    audio.embed_audio = false;
    m2d::write_file_atomic(dir + "/motion.html", m2d::render_viewer_3d_html(scene, audio));
  } catch (const nlohmann::json::exception& e) {
    std::fprintf(stderr, "write_motion_fixture: %s: %s\n", argv[3], e.what());
    return 3;
  } catch (const m2d::Error& e) {
    std::fprintf(stderr, "write_motion_fixture: %s\n", e.what());
    return m2d::exit_code(e.status());
  }
  return 0;
}
