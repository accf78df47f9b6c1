// A joint hierarchy with rest offsets, and motion on it as a root translation plus one local
// rotation per joint per frame: what BVH, glTF and every character rig use. World positions
// come from forward kinematics (forward_kinematics below); the dance-beat detector, the metrics
// and the 2D pictures use those positions.
//
// Conventions (docs/dance_library.md): right-handed, y up, the dancer faces +z, metres.
// Quaternions are unit, stored x, y, z, w, and rotate column vectors: a joint's world rotation
// is parent_world * local, its world position parent_world_pos + parent_world * offset.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace m2d {

using Vec3 = std::array<float, 3>;
using Quat = std::array<float, 4>;  // x, y, z, w

struct Skeleton {
  std::vector<std::string> names;  // unique joint names; joint 0 is the root
  std::vector<int> parents;        // parents[0] = -1; parents[j] < j for every other joint
  std::vector<Vec3> offsets;       // rest offset of each joint from its parent, metres (root: 0)
  int joints() const { return static_cast<int>(names.size()); }
  int find(const std::string& name) const;  // index, or -1
  // Throws Error(bad_argument) naming the joint and the rule: sizes agree, names unique and
  // non-empty, parents[0] = -1 and parents[j] in [0, j), offsets finite.
  void validate() const;
};

struct SkeletonMotion {
  float fps = 30;
  int frames = 0;
  std::vector<float> root_translation;  // [frames, 3]: the root joint's position, metres
  std::vector<float> rotations;         // [frames, joints, 4]: local unit quaternions (x, y, z, w)
  const float* rotation(int frame, int joint, int joints) const {
    return rotations.data() + (static_cast<size_t>(frame) * joints + joint) * 4;
  }
};

// [frames, joints, 3] world positions (metres) of every joint.
std::vector<float> forward_kinematics(const Skeleton& skeleton, const SkeletonMotion& motion);

// Quaternion helpers (unit quaternions, x y z w).
Quat quat_multiply(const Quat& a, const Quat& b);
Vec3 quat_rotate(const Quat& q, const Vec3& v);
Quat quat_normalize(const Quat& q);
// Shortest-path spherical interpolation: t = 0 gives a, t = 1 gives b (or -b).
Quat quat_slerp(const Quat& a, Quat b, float t);
Quat quat_from_axis_angle(const Vec3& axis, float radians);

}  // namespace m2d
