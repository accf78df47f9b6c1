// Writes the synthetic humanoid's motion (humanoid.h) for the real-client tests
// (tests/dance/clients/): <dir>/motion.bvh, <dir>/motion.glb through m2d's writers, and
// <dir>/motion.joints.npy, [frames, joints, 3] world positions from m2d's forward kinematics in
// the skeleton's joint order (the names of m2d-infer's outputs: <song>.bvh, .glb, .joints.npy).
//   write_motion_fixture DIR FRAMES FPS
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/error.h"
#include "common/npy.h"
#include "dance/bvh_write.h"
#include "dance/gltf_write.h"
#include "humanoid.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: write_motion_fixture DIR FRAMES FPS\n");
    return 2;
  }
  try {
    const std::string dir = argv[1];
    const int frames = std::atoi(argv[2]);
    const float fps = static_cast<float>(std::atof(argv[3]));
    const m2d::Skeleton s = m2d_test::humanoid();
    const m2d::SkeletonMotion m = m2d_test::humanoid_motion(s, frames, fps);
    m2d::write_skeleton_bvh(dir + "/motion.bvh", s, m);
    m2d::write_skeleton_glb(dir + "/motion.glb", s, m);
    const std::vector<float> fk = m2d::forward_kinematics(s, m);
    m2d::npy_write_f32(dir + "/motion.joints.npy", fk.data(), {frames, s.joints(), 3});
  } catch (const m2d::Error& e) {
    std::fprintf(stderr, "write_motion_fixture: %s\n", e.what());
    return m2d::exit_code(e.status());
  }
  return 0;
}
