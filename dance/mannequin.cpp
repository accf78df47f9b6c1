// The procedural mannequin of dance/mannequin.h.
#include "dance/mannequin.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 scale(const Vec3& a, float s) { return {a[0] * s, a[1] * s, a[2] * s}; }
float dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
float norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

// Appends a hexahedron given its 8 corners (bottom face 0-3, top face 4-7, same winding) with a
// flat normal per face; each face's winding is chosen so that its normal points away from the
// centre, whatever the corners' handedness.
void add_hexahedron(MannequinMesh& m, const Vec3 (&c)[8], int joint) {
  static const int faces[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
  Vec3 centre = {0, 0, 0};
  for (const Vec3& v : c) centre = add(centre, scale(v, 1.0f / 8));
  for (const auto& f : faces) {
    Vec3 n = cross(sub(c[f[1]], c[f[0]]), sub(c[f[3]], c[f[0]]));
    const Vec3 face_centre = scale(add(add(c[f[0]], c[f[1]]), add(c[f[2]], c[f[3]])), 0.25f);
    const bool flip = dot(n, sub(face_centre, centre)) < 0;
    if (flip) n = scale(n, -1);
    const float len = norm(n);
    n = len > 0 ? scale(n, 1 / len) : Vec3{0, 1, 0};
    const uint32_t base = static_cast<uint32_t>(m.joints.size());
    for (int k = 0; k < 4; ++k) {
      for (int a = 0; a < 3; ++a) m.positions.push_back(c[f[k]][a]), m.normals.push_back(n[a]);
      m.joints.push_back(static_cast<uint16_t>(joint));
    }
    // Corners 0 1 2 3 wind counter-clockwise around n unless flipped.
    const uint32_t order[6] = {0, 1, 2, 0, 2, 3};
    for (uint32_t k : order) m.indices.push_back(base + (flip ? (4 - k) % 4 : k));
  }
}

// A box from a to b, half-width w at a and w_b at b, cross-section axes perpendicular to a-b.
void add_bone_box(MannequinMesh& m, const Vec3& a, const Vec3& b, float w, float w_b, int joint) {
  const Vec3 d = sub(b, a);
  const float len = norm(d);
  const Vec3 axis = scale(d, 1 / len);
  // Any reference not parallel to the bone gives the cross-section's axes.
  const Vec3 ref = std::fabs(axis[1]) < 0.9f ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
  Vec3 u = cross(axis, ref);
  u = scale(u, 1 / norm(u));
  const Vec3 v = cross(axis, u);
  const float su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
  Vec3 c[8];
  for (int k = 0; k < 4; ++k) {
    c[k] = add(a, add(scale(u, su[k] * w), scale(v, sv[k] * w)));
    c[k + 4] = add(b, add(scale(u, su[k] * w_b), scale(v, sv[k] * w_b)));
  }
  add_hexahedron(m, c, joint);
}

void add_cube(MannequinMesh& m, const Vec3& centre, float h, int joint) {
  Vec3 c[8];
  const float sx[4] = {-1, 1, 1, -1}, sz[4] = {-1, -1, 1, 1};
  for (int k = 0; k < 4; ++k) {
    c[k] = {centre[0] + sx[k] * h, centre[1] - h, centre[2] + sz[k] * h};
    c[k + 4] = {centre[0] + sx[k] * h, centre[1] + h, centre[2] + sz[k] * h};
  }
  add_hexahedron(m, c, joint);
}

}  // namespace

std::vector<Vec3> rest_world_positions(const Skeleton& s, const Vec3& rest_root) {
  std::vector<Vec3> w(static_cast<size_t>(s.joints()));
  for (int j = 0; j < s.joints(); ++j) w[j] = s.parents[j] < 0 ? rest_root : add(w[s.parents[j]], s.offsets[j]);
  return w;
}

Vec3 rest_root_translation(const Skeleton& s) {
  const std::vector<Vec3> w = rest_world_positions(s, {0, 0, 0});
  float low = 0;
  for (const Vec3& p : w) low = std::min(low, p[1]);
  return {0, -low, 0};
}

MannequinMesh build_mannequin(const Skeleton& s, const Vec3& rest_root) {
  s.validate();
  if (s.joints() > 65535)
    throw Error(Status::bad_argument, "mannequin: " + std::to_string(s.joints()) + " joints; at most 65535 fit a 16-bit joint index");
  const std::vector<Vec3> w = rest_world_positions(s, rest_root);
  // The figure's height sets the thickness of the limbs, so a skeleton in other units or
  // proportions still looks like a figure.
  float lo = w[0][1], hi = w[0][1];
  for (const Vec3& p : w) lo = std::min(lo, p[1]), hi = std::max(hi, p[1]);
  const float height = std::max(hi - lo, 0.1f);
  std::vector<int> children(static_cast<size_t>(s.joints()), 0);
  for (int j = 1; j < s.joints(); ++j) ++children[s.parents[j]];
  // The head: the first joint named so (CMU's "Head" / "head"), else none; a leaf whose bone
  // points up then stands in for it.
  int head = -1;
  for (int j = 0; j < s.joints() && head < 0; ++j) {
    std::string n = s.names[j];
    for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (n == "head") head = j;
  }
  const float head_half = 0.06f * height;
  MannequinMesh m;
  for (int j = 1; j < s.joints(); ++j) {
    const int p = s.parents[j];
    const float len = norm(s.offsets[j]);
    if (len < 1e-3f * height) continue;  // coincident joints: nothing to draw
    const float half = std::clamp(0.14f * len, 0.016f * height, 0.045f * height);
    // A bone moves with its parent joint: the parent's rotation swings the segment.
    add_bone_box(m, w[p], w[j], half, 0.8f * half, p);
    if (j == head || (head < 0 && children[j] == 0 && s.offsets[j][1] > 0.7f * len)) {
      add_cube(m, {w[j][0], w[j][1] + 0.7f * head_half, w[j][2]}, head_half, j);  // the skull sits above the joint
    } else if (children[j] == 0) {
      add_cube(m, w[j], std::clamp(0.3f * len, 0.012f * height, 0.04f * height), j);  // hands, toes, fingers, eyes
    }
  }
  // Every joint drives some vertices, even one whose bones are all of zero length (CMU's hip
  // joints): importers that keep only weighted bones (assimp) then keep the whole skeleton.
  std::vector<bool> used(static_cast<size_t>(s.joints()), false);
  for (uint16_t j : m.joints) used[j] = true;
  for (int j = 0; j < s.joints(); ++j)
    if (!used[j]) add_cube(m, w[j], (m.joints.empty() ? 0.05f : 0.012f) * height, j);
  return m;
}

}  // namespace m2d
