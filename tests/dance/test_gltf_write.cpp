// The GLB writer and the mannequin: the container, the skin, and an animation that, sampled
// at its keys and composed down the node tree, gives m2d's forward kinematics.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "dance/gltf_write.h"
#include "dance/mannequin.h"
#include "humanoid.h"

using namespace m2d;
using nlohmann::json;

namespace {

struct Glb {
  json doc;
  std::string bin;
  uint32_t length = 0;
};

uint32_t u32(const std::string& s, size_t at) {
  uint32_t v;
  std::memcpy(&v, s.data() + at, 4);
  return v;
}

Glb parse_glb(const std::string& bytes) {
  Glb g;
  REQUIRE(bytes.size() >= 28);
  REQUIRE(u32(bytes, 0) == 0x46546C67);  // "glTF"
  REQUIRE(u32(bytes, 4) == 2);
  g.length = u32(bytes, 8);
  const uint32_t json_len = u32(bytes, 12);
  REQUIRE(u32(bytes, 16) == 0x4E4F534A);
  REQUIRE(json_len % 4 == 0);
  g.doc = json::parse(bytes.substr(20, json_len));
  const size_t bin_at = 20 + json_len;
  const uint32_t bin_len = u32(bytes, bin_at);
  REQUIRE(u32(bytes, bin_at + 4) == 0x004E4942);
  g.bin = bytes.substr(bin_at + 8, bin_len);
  return g;
}

std::vector<float> floats(const Glb& g, int accessor) {
  const json& a = g.doc["accessors"][accessor];
  const json& v = g.doc["bufferViews"][a["bufferView"].get<int>()];
  const size_t width = std::map<std::string, size_t>{{"SCALAR", 1}, {"VEC3", 3}, {"VEC4", 4}, {"MAT4", 16}}.at(a["type"]);
  std::vector<float> out(a["count"].get<size_t>() * width);
  REQUIRE(a["componentType"] == 5126);
  REQUIRE(v["byteLength"].get<size_t>() == out.size() * 4);
  std::memcpy(out.data(), g.bin.data() + v["byteOffset"].get<size_t>(), out.size() * 4);
  return out;
}

}  // namespace

TEST_CASE("mannequin: every bone has a box, normals are unit and point outwards") {
  const Skeleton s = m2d_test::humanoid();
  const Vec3 root = rest_root_translation(s);
  const MannequinMesh m = build_mannequin(s, root);
  REQUIRE(m.vertices() > 0);
  CHECK(m.positions.size() == size_t(m.vertices()) * 3);
  CHECK(m.normals.size() == size_t(m.vertices()) * 3);
  CHECK(m.indices.size() % 3 == 0);
  std::vector<int> per_joint(s.joints(), 0);
  for (uint16_t j : m.joints) {
    REQUIRE(j < s.joints());
    ++per_joint[j];
  }
  for (int j = 0; j < s.joints(); ++j) CHECK(per_joint[j] > 0);  // every joint moves some of the figure
  Skeleton zero = s;  // coincident joints (CMU's hip joints) still get vertices
  zero.offsets[1] = {0, 0, 0};
  const MannequinMesh mz = build_mannequin(zero, rest_root_translation(zero));
  CHECK(std::count(mz.joints.begin(), mz.joints.end(), uint16_t(1)) > 0);
  float low = 1e9f;
  for (size_t i = 0; i < m.positions.size(); i += 3) low = std::min(low, m.positions[i + 1]);
  CHECK(low > -0.1f);  // the rest pose stands about on the floor
  double volume = 0;   // each closed box adds a positive volume when its faces wind outwards
  for (size_t t = 0; t < m.indices.size(); t += 3) {
    const float* a = &m.positions[m.indices[t] * 3];
    const float* b = &m.positions[m.indices[t + 1] * 3];
    const float* c = &m.positions[m.indices[t + 2] * 3];
    volume += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
    const float* n = &m.normals[m.indices[t] * 3];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float cr[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    CHECK(cr[0] * n[0] + cr[1] * n[1] + cr[2] * n[2] >= 0);  // winding agrees with the normal
  }
  CHECK(volume > 0);
  for (size_t i = 0; i < m.normals.size(); i += 3)
    CHECK(std::fabs(std::sqrt(m.normals[i] * m.normals[i] + m.normals[i + 1] * m.normals[i + 1] + m.normals[i + 2] * m.normals[i + 2]) - 1) < 1e-5);
}

TEST_CASE("glb: container, skin and mesh are well-formed") {
  const Skeleton s = m2d_test::humanoid();
  const SkeletonMotion m = m2d_test::humanoid_motion(s, 45, 30);
  const std::string bytes = skeleton_motion_to_glb(s, m);
  const Glb g = parse_glb(bytes);
  CHECK(g.length == bytes.size());
  CHECK(g.doc["asset"]["version"] == "2.0");
  const int J = s.joints();
  REQUIRE(g.doc["nodes"].size() == size_t(J) + 1);
  for (int j = 0; j < J; ++j) CHECK(g.doc["nodes"][j]["name"] == s.names[j]);
  const json& skin = g.doc["skins"][0];
  CHECK(skin["joints"].size() == size_t(J));
  const std::vector<float> ibm = floats(g, skin["inverseBindMatrices"]);
  CHECK(ibm.size() == size_t(J) * 16);
  const json& prim = g.doc["meshes"][0]["primitives"][0];
  const json& pos = g.doc["accessors"][prim["attributes"]["POSITION"].get<int>()];
  const std::vector<float> p = floats(g, prim["attributes"]["POSITION"]);
  for (int k = 0; k < 3; ++k) {
    float lo = 1e9f, hi = -1e9f;
    for (size_t i = k; i < p.size(); i += 3) lo = std::min(lo, p[i]), hi = std::max(hi, p[i]);
    CHECK(pos["min"][k].get<float>() == lo);
    CHECK(pos["max"][k].get<float>() == hi);
  }
  CHECK(g.doc["nodes"][J]["skin"] == 0);
  const json& anim = g.doc["animations"][0];
  CHECK(anim["channels"].size() == size_t(J) + 1);  // a rotation per joint, the root's translation
  for (const json& smp : anim["samplers"]) CHECK(smp["interpolation"] == "LINEAR");
  const std::vector<float> times = floats(g, anim["samplers"][0]["input"]);
  REQUIRE(times.size() == 45);
  CHECK(times[30] == doctest::Approx(1.0));
}

TEST_CASE("glb: the animation composed down the node tree reproduces forward kinematics") {
  const Skeleton s = m2d_test::humanoid();
  const SkeletonMotion m = m2d_test::humanoid_motion(s, 60, 30, 0.4f);
  const Glb g = parse_glb(skeleton_motion_to_glb(s, m));
  const int J = s.joints();
  std::vector<std::vector<float>> rot(J), trans(J);
  for (const json& c : g.doc["animations"][0]["channels"]) {
    const int node = c["target"]["node"], smp = c["sampler"];
    const std::vector<float> v = floats(g, g.doc["animations"][0]["samplers"][smp]["output"]);
    (c["target"]["path"] == "rotation" ? rot : trans)[node] = v;
  }
  std::vector<int> parent(J, -1);
  for (int j = 0; j < J; ++j)
    for (const json& k : g.doc["nodes"][j].value("children", json::array())) parent[k.get<int>()] = j;
  const std::vector<float> fk = forward_kinematics(s, m);
  double worst = 0, worst_hemisphere = 1;
  std::vector<Quat> wr(J);
  std::vector<Vec3> wp(J);
  for (int f = 0; f < m.frames; ++f)
    for (int j = 0; j < J; ++j) {
      REQUIRE(rot[j].size() == size_t(m.frames) * 4);
      const Quat q = {rot[j][f * 4], rot[j][f * 4 + 1], rot[j][f * 4 + 2], rot[j][f * 4 + 3]};
      if (f > 0)
        worst_hemisphere = std::min(worst_hemisphere, double(q[0]) * rot[j][f * 4 - 4] + q[1] * rot[j][f * 4 - 3] +
                                                          q[2] * rot[j][f * 4 - 2] + q[3] * rot[j][f * 4 - 1]);
      Vec3 t;
      for (int k = 0; k < 3; ++k) t[k] = trans[j].empty() ? g.doc["nodes"][j]["translation"][k].get<float>() : trans[j][f * 3 + k];
      if (parent[j] < 0) {
        wr[j] = q, wp[j] = t;
      } else {
        wr[j] = quat_multiply(wr[parent[j]], q);
        const Vec3 d = quat_rotate(wr[parent[j]], t);
        for (int k = 0; k < 3; ++k) wp[j][k] = wp[parent[j]][k] + d[k];
      }
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(double(wp[j][k]) - fk[(size_t(f) * J + j) * 3 + k]));
    }
  CAPTURE(worst);
  CHECK(worst < 1e-5);
  CHECK(worst_hemisphere >= 0);  // consecutive keys never take the long way round
}

TEST_CASE("glb: bad motion is refused before anything is written") {
  const Skeleton s = m2d_test::humanoid();
  SkeletonMotion m = m2d_test::humanoid_motion(s, 5, 30);
  m.rotations[10] = std::nanf("");
  CHECK_THROWS_WITH_AS(skeleton_motion_to_glb(s, m), doctest::Contains("glTF output: frame 0, joint 'LeftUpLeg'"), Error);
}
