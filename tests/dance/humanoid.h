// A synthetic 31-joint humanoid named like the CMU motion-capture BVH skeleton (Hips,
// LeftUpLeg, ..., RThumb; metres, y up, facing +z, arms out in a T pose) and a motion that
// turns every joint about its own axis at its own rate, walks the root forward and turns it,
// and drives one joint through the Z-X-Y gimbal lock (x = 90 degrees). Built by the tests, so
// no motion-capture file is needed.
#pragma once

#include <cmath>
#include <vector>

#include "dance/skeleton.h"

namespace m2d_test {

inline m2d::Skeleton humanoid() {
  struct J { const char* name; int parent; float x, y, z; };
  static const J joints[] = {
      {"Hips", -1, 0, 0, 0},
      {"LHipJoint", 0, 0.09f, -0.06f, 0},  {"LeftUpLeg", 1, 0.03f, -0.08f, 0.01f}, {"LeftLeg", 2, 0, -0.42f, 0},
      {"LeftFoot", 3, 0, -0.40f, -0.02f},  {"LeftToeBase", 4, 0, -0.05f, 0.14f},
      {"RHipJoint", 0, -0.09f, -0.06f, 0}, {"RightUpLeg", 6, -0.03f, -0.08f, 0.01f}, {"RightLeg", 7, 0, -0.42f, 0},
      {"RightFoot", 8, 0, -0.40f, -0.02f}, {"RightToeBase", 9, 0, -0.05f, 0.14f},
      {"LowerBack", 0, 0, 0.06f, -0.01f},  {"Spine", 11, 0, 0.12f, 0}, {"Spine1", 12, 0, 0.12f, 0.01f},
      {"Neck", 13, 0, 0.10f, 0},           {"Neck1", 14, 0, 0.06f, 0.01f}, {"Head", 15, 0, 0.08f, 0.02f},
      {"LeftShoulder", 13, 0.04f, 0.07f, 0}, {"LeftArm", 17, 0.14f, 0, 0}, {"LeftForeArm", 18, 0.27f, 0, 0},
      {"LeftHand", 19, 0.25f, 0, 0},       {"LeftFingerBase", 20, 0.04f, 0, 0}, {"LeftHandIndex1", 21, 0.05f, 0, 0},
      {"LThumb", 20, 0.03f, 0, 0.03f},
      {"RightShoulder", 13, -0.04f, 0.07f, 0}, {"RightArm", 24, -0.14f, 0, 0}, {"RightForeArm", 25, -0.27f, 0, 0},
      {"RightHand", 26, -0.25f, 0, 0},     {"RightFingerBase", 27, -0.04f, 0, 0}, {"RightHandIndex1", 28, -0.05f, 0, 0},
      {"RThumb", 27, -0.03f, 0, 0.03f},
  };
  m2d::Skeleton s;
  for (const J& j : joints) {
    s.names.push_back(j.name);
    s.parents.push_back(j.parent);
    s.offsets.push_back({j.x, j.y, j.z});
  }
  return s;
}

// `frames` frames at `fps`; `phase` shifts every joint's oscillation (two phases give two
// different dances on the same skeleton).
inline m2d::SkeletonMotion humanoid_motion(const m2d::Skeleton& s, int frames, float fps, float phase = 0) {
  const int J = s.joints();
  m2d::SkeletonMotion m;
  m.fps = fps;
  m.frames = frames;
  m.root_translation.resize(static_cast<size_t>(frames) * 3);
  m.rotations.resize(static_cast<size_t>(frames) * J * 4);
  for (int f = 0; f < frames; ++f) {
    const double t = f / static_cast<double>(fps);
    float* r = &m.root_translation[static_cast<size_t>(f) * 3];
    r[0] = static_cast<float>(0.3 * std::sin(1.1 * t + phase));
    r[1] = static_cast<float>(0.93 + 0.04 * std::sin(4.0 * t + phase));
    r[2] = static_cast<float>(0.25 * t);
    for (int j = 0; j < J; ++j) {
      m2d::Vec3 axis = {static_cast<float>(std::sin(1.3 * j + 0.2)), static_cast<float>(std::cos(0.7 * j)),
                        static_cast<float>(std::sin(2.1 * j + 0.5))};
      double angle = 0.5 * std::sin(2 * M_PI * (0.4 + 0.07 * (j % 5)) * t + 0.9 * j + phase);
      if (j == 0) axis = {0, 1, 0}, angle = 1.5 * std::sin(0.6 * t + phase);  // the root turns
      m2d::Quat q = m2d::quat_from_axis_angle(axis, static_cast<float>(angle));
      if (j == 19)  // LeftForeArm passes through x = 90 degrees: the Z-X-Y Euler gimbal lock
        q = m2d::quat_multiply(m2d::quat_from_axis_angle({1, 0, 0}, static_cast<float>(M_PI / 2 + 0.3 * std::sin(2 * t))), q);
      for (int k = 0; k < 4; ++k) m.rotations[(static_cast<size_t>(f) * J + j) * 4 + k] = q[k];
    }
  }
  return m;
}

}  // namespace m2d_test
