// The BVH writer of dance/bvh_write.h.
#include "dance/bvh_write.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/motion_check.h"

namespace m2d {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegrees = 180.0 / kPi;

void append_number(std::string& s, double v) {
  char buf[32];
  // 6 decimals: a micrometre, or 2e-8 radians; "-0.000000" is printed as "0.000000".
  std::snprintf(buf, sizeof buf, "%.6f", std::fabs(v) < 5e-7 ? 0.0 : v);
  s += buf;
}

// The Euler triple closest to `prev`: each angle moved by whole turns, and of the two triples
// that give the same rotation ((z, x, y) and (z + pi, pi - x, y + pi)) the nearer one. Keeps
// the curves free of 360-degree jumps, so importers that interpolate Euler keys do not spin.
Vec3 nearest_euler(const Vec3& e, const Vec3& prev) {
  auto unwrap = [](double a, double ref) { return a + 2 * kPi * std::round((ref - a) / (2 * kPi)); };
  const Vec3 alt = {static_cast<float>(e[0] + kPi), static_cast<float>(kPi - e[1]), static_cast<float>(e[2] + kPi)};
  Vec3 best = e;
  double best_d = 1e300;
  for (const Vec3& c : {e, alt}) {
    Vec3 u;
    double d = 0;
    for (int k = 0; k < 3; ++k) {
      u[k] = static_cast<float>(unwrap(c[k], prev[k]));
      d += (u[k] - prev[k]) * double(u[k] - prev[k]);
    }
    if (d < best_d) best_d = d, best = u;
  }
  return best;
}

void write_joint(std::string& s, const Skeleton& sk, const std::vector<std::vector<int>>& children, int j, int depth) {
  const std::string indent(static_cast<size_t>(depth), '\t');
  s += indent + (j == 0 ? "ROOT " : "JOINT ") + sk.names[j] + "\n" + indent + "{\n";
  s += indent + "\tOFFSET ";
  for (int k = 0; k < 3; ++k) append_number(s, sk.offsets[j][k]), s += k < 2 ? " " : "\n";
  s += indent + (j == 0 ? "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                        : "\tCHANNELS 3 Zrotation Xrotation Yrotation\n");
  if (children[j].empty()) {
    // The End Site carries the bone's direction on (the tail of the last bone in Blender).
    Vec3 end = {sk.offsets[j][0] * 0.25f, sk.offsets[j][1] * 0.25f, sk.offsets[j][2] * 0.25f};
    if (std::sqrt(end[0] * end[0] + end[1] * end[1] + end[2] * end[2]) < 1e-4f) end = {0, 0.05f, 0};
    s += indent + "\tEnd Site\n" + indent + "\t{\n" + indent + "\t\tOFFSET ";
    for (int k = 0; k < 3; ++k) append_number(s, end[k]), s += k < 2 ? " " : "\n";
    s += indent + "\t}\n";
  }
  for (int c : children[j]) write_joint(s, sk, children, c, depth + 1);
  s += indent + "}\n";
}

}  // namespace

Vec3 quat_to_euler_zxy(const Quat& q0) {
  const Quat q = quat_normalize(q0);
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const double m00 = 1 - 2 * (y * y + z * z), m01 = 2 * (x * y - z * w);
  const double m10 = 2 * (x * y + z * w), m11 = 1 - 2 * (x * x + z * z);
  const double m20 = 2 * (x * z - y * w), m21 = 2 * (y * z + x * w), m22 = 1 - 2 * (x * x + y * y);
  // M = Rz(c) Rx(a) Ry(b): M21 = sin a, (M01, M11) = cos a (-sin c, cos c), (M20, M22) = cos a (-sin b, cos b).
  const double cos_a = std::sqrt(m01 * m01 + m11 * m11);
  const double a = std::atan2(m21, cos_a);
  double b, c;
  if (cos_a > 1e-6) {
    c = std::atan2(-m01, m11);
    b = std::atan2(-m20, m22);
  } else {  // gimbal lock: only c + b (or c - b) is defined; put it all in c
    b = 0;
    c = std::atan2(m10, m00);
  }
  return {static_cast<float>(c), static_cast<float>(a), static_cast<float>(b)};
}

Quat euler_zxy_to_quat(const Vec3& e) {
  const Quat qz = quat_from_axis_angle({0, 0, 1}, e[0]), qx = quat_from_axis_angle({1, 0, 0}, e[1]),
             qy = quat_from_axis_angle({0, 1, 0}, e[2]);
  return quat_multiply(quat_multiply(qz, qx), qy);
}

std::string skeleton_motion_to_bvh(const Skeleton& sk, const SkeletonMotion& m) {
  check_skeleton_motion(sk, m, "BVH output");
  const int J = sk.joints();
  std::vector<std::vector<int>> children(static_cast<size_t>(J));
  for (int j = 1; j < J; ++j) children[sk.parents[j]].push_back(j);
  std::string s = "HIERARCHY\n";
  write_joint(s, sk, children, 0, 0);
  char head[96];
  std::snprintf(head, sizeof head, "MOTION\nFrames: %d\nFrame Time: %.8f\n", m.frames, 1.0 / m.fps);
  s += head;
  // Channel order in each line follows the hierarchy's depth-first order.
  std::vector<int> order;
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    order.push_back(j);
    for (auto it = children[j].rbegin(); it != children[j].rend(); ++it) stack.push_back(*it);
  }
  std::vector<Vec3> prev(static_cast<size_t>(J), Vec3{0, 0, 0});
  s.reserve(s.size() + static_cast<size_t>(m.frames) * (J * 3 + 3) * 11);
  for (int f = 0; f < m.frames; ++f) {
    for (int k = 0; k < 3; ++k) append_number(s, m.root_translation[static_cast<size_t>(f) * 3 + k]), s += ' ';
    for (size_t i = 0; i < order.size(); ++i) {
      const int j = order[i];
      const float* r = m.rotation(f, j, J);
      Vec3 e = quat_to_euler_zxy({r[0], r[1], r[2], r[3]});
      if (f > 0) e = nearest_euler(e, prev[j]);
      prev[j] = e;
      for (int k = 0; k < 3; ++k) {
        append_number(s, e[k] * kDegrees);
        if (i + 1 < order.size() || k < 2) s += ' ';
      }
    }
    s += '\n';
  }
  return s;
}

void write_skeleton_bvh(const std::string& path, const Skeleton& skeleton, const SkeletonMotion& motion) {
  std::string text;
  try {
    text = skeleton_motion_to_bvh(skeleton, motion);
  } catch (const Error& e) {
    throw Error(e.status(), path + ": " + e.what());
  }
  write_file_atomic(path, text);
}

}  // namespace m2d
