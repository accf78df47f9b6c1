// Forward kinematics and the quaternion helpers of dance/skeleton.h.
#include "dance/skeleton.h"

#include <cmath>
#include <set>

#include "common/error.h"

namespace m2d {

int Skeleton::find(const std::string& name) const {
  for (size_t j = 0; j < names.size(); ++j)
    if (names[j] == name) return static_cast<int>(j);
  return -1;
}

void Skeleton::validate() const {
  if (names.empty()) throw Error(Status::bad_argument, "skeleton: no joints");
  if (parents.size() != names.size() || offsets.size() != names.size())
    throw Error(Status::bad_argument, "skeleton: " + std::to_string(names.size()) + " names, " +
                                          std::to_string(parents.size()) + " parents, " +
                                          std::to_string(offsets.size()) + " offsets; they must agree");
  std::set<std::string> seen;
  for (size_t j = 0; j < names.size(); ++j) {
    if (names[j].empty()) throw Error(Status::bad_argument, "skeleton: joint " + std::to_string(j) + " has no name");
    if (!seen.insert(names[j]).second)
      throw Error(Status::bad_argument, "skeleton: joint name '" + names[j] + "' appears twice");
    const int p = parents[j];
    if (j == 0 ? p != -1 : (p < 0 || p >= static_cast<int>(j)))
      throw Error(Status::bad_argument, "skeleton: joint '" + names[j] + "' has parent " + std::to_string(p) +
                                            (j == 0 ? "; the root's parent must be -1" : "; a parent must come before its child"));
    for (float v : offsets[j])
      if (!std::isfinite(v)) throw Error(Status::bad_argument, "skeleton: joint '" + names[j] + "' has a non-finite offset");
  }
}

Quat quat_multiply(const Quat& a, const Quat& b) {
  return {a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
          a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
          a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
          a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]};
}

Vec3 quat_rotate(const Quat& q, const Vec3& v) {
  // v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
  const float ux = q[0], uy = q[1], uz = q[2], w = q[3];
  const float tx = 2 * (uy * v[2] - uz * v[1]), ty = 2 * (uz * v[0] - ux * v[2]), tz = 2 * (ux * v[1] - uy * v[0]);
  return {v[0] + w * tx + (uy * tz - uz * ty), v[1] + w * ty + (uz * tx - ux * tz), v[2] + w * tz + (ux * ty - uy * tx)};
}

Quat quat_normalize(const Quat& q) {
  const double n = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3]);
  if (!(n > 0)) return {0, 0, 0, 1};
  return {float(q[0] / n), float(q[1] / n), float(q[2] / n), float(q[3] / n)};
}

Quat quat_slerp(const Quat& a, Quat b, float t) {
  double dot = double(a[0]) * b[0] + double(a[1]) * b[1] + double(a[2]) * b[2] + double(a[3]) * b[3];
  if (dot < 0) {  // shortest path: q and -q are the same rotation
    for (float& v : b) v = -v;
    dot = -dot;
  }
  double wa, wb;
  if (dot > 0.9995) {  // nearly equal: linear interpolation is exact enough and avoids 0/0
    wa = 1 - t;
    wb = t;
  } else {
    const double theta = std::acos(dot), s = std::sin(theta);
    wa = std::sin((1 - t) * theta) / s;
    wb = std::sin(t * theta) / s;
  }
  return quat_normalize({float(wa * a[0] + wb * b[0]), float(wa * a[1] + wb * b[1]), float(wa * a[2] + wb * b[2]),
                         float(wa * a[3] + wb * b[3])});
}

Quat quat_from_axis_angle(const Vec3& axis, float radians) {
  const double n = std::sqrt(double(axis[0]) * axis[0] + double(axis[1]) * axis[1] + double(axis[2]) * axis[2]);
  if (!(n > 0)) return {0, 0, 0, 1};
  const double s = std::sin(radians / 2) / n;
  return {float(axis[0] * s), float(axis[1] * s), float(axis[2] * s), float(std::cos(radians / 2))};
}

std::vector<float> forward_kinematics(const Skeleton& skeleton, const SkeletonMotion& motion) {
  const int J = skeleton.joints(), F = motion.frames;
  if (motion.root_translation.size() != static_cast<size_t>(F) * 3 ||
      motion.rotations.size() != static_cast<size_t>(F) * J * 4)
    throw Error(Status::bad_argument, "forward_kinematics: motion arrays do not match " + std::to_string(F) +
                                          " frames x " + std::to_string(J) + " joints");
  std::vector<float> out(static_cast<size_t>(F) * J * 3);
  std::vector<Quat> world_rot(static_cast<size_t>(J));
  for (int f = 0; f < F; ++f) {
    float* pos = out.data() + static_cast<size_t>(f) * J * 3;
    for (int j = 0; j < J; ++j) {
      const float* r = motion.rotation(f, j, J);
      const Quat local = {r[0], r[1], r[2], r[3]};
      const int p = skeleton.parents[j];
      if (p < 0) {
        world_rot[j] = local;
        for (int k = 0; k < 3; ++k) pos[j * 3 + k] = motion.root_translation[static_cast<size_t>(f) * 3 + k];
      } else {
        world_rot[j] = quat_multiply(world_rot[p], local);
        const Vec3 d = quat_rotate(world_rot[p], skeleton.offsets[j]);
        for (int k = 0; k < 3; ++k) pos[j * 3 + k] = pos[p * 3 + k] + d[k];
      }
    }
  }
  return out;
}

}  // namespace m2d
