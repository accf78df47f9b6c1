// The GLB writer of dance/gltf_write.h. Layout of the binary chunk, in order, each view
// 4-byte aligned: positions, normals, joint indices (u16 x4), weights (f32 x4), triangle
// indices (u32), inverse bind matrices (mat4, column-major), key times, the root's
// translations, then one rotation array per joint.
#include "dance/gltf_write.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/mannequin.h"
#include "dance/motion_check.h"

namespace m2d {
namespace {

using nlohmann::json;

// glTF constants (glTF 2.0 spec, section 5).
constexpr int kFloat = 5126, kUnsignedShort = 5123, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr uint32_t kGlbMagic = 0x46546C67, kChunkJson = 0x4E4F534A, kChunkBin = 0x004E4942;

class Builder {
 public:
  json accessors = json::array(), views = json::array();
  std::string bin;

  // Appends a view of `bytes` bytes and an accessor on it; returns the accessor's index.
  int add(const void* data, size_t bytes, int component, const char* type, size_t count, int target = 0,
          const json& min = nullptr, const json& max = nullptr) {
    while (bin.size() % 4) bin.push_back('\0');
    json view = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target) view["target"] = target;
    bin.append(static_cast<const char*>(data), bytes);
    views.push_back(view);
    json acc = {{"bufferView", views.size() - 1}, {"componentType", component}, {"count", count}, {"type", type}};
    if (!min.is_null()) acc["min"] = min, acc["max"] = max;
    accessors.push_back(acc);
    return static_cast<int>(accessors.size() - 1);
  }
};

json bounds(const std::vector<float>& v, int width, bool want_max) {
  json out = json::array();
  for (int k = 0; k < width; ++k) {
    float b = v[k];
    for (size_t i = k; i < v.size(); i += width) b = want_max ? std::max(b, v[i]) : std::min(b, v[i]);
    out.push_back(b);
  }
  return out;
}

void put_u32(std::string& s, uint32_t v) {
  for (int k = 0; k < 4; ++k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}

}  // namespace

std::string skeleton_motion_to_glb(const Skeleton& sk, const SkeletonMotion& m, const GltfOptions& opt) {
  check_skeleton_motion(sk, m, "glTF output");
  const int J = sk.joints();
  const Vec3 rest_root = rest_root_translation(sk);
  const MannequinMesh mesh = build_mannequin(sk, rest_root);
  const std::vector<Vec3> rest = rest_world_positions(sk, rest_root);
  Builder b;

  const size_t V = static_cast<size_t>(mesh.vertices());
  const int pos = b.add(mesh.positions.data(), mesh.positions.size() * 4, kFloat, "VEC3", V, kArrayBuffer,
                        bounds(mesh.positions, 3, false), bounds(mesh.positions, 3, true));
  const int nrm = b.add(mesh.normals.data(), mesh.normals.size() * 4, kFloat, "VEC3", V, kArrayBuffer);
  std::vector<uint16_t> joints4(V * 4, 0);
  std::vector<float> weights4(V * 4, 0);
  for (size_t i = 0; i < V; ++i) joints4[i * 4] = mesh.joints[i], weights4[i * 4] = 1;
  const int jnt = b.add(joints4.data(), joints4.size() * 2, kUnsignedShort, "VEC4", V, kArrayBuffer);
  const int wgt = b.add(weights4.data(), weights4.size() * 4, kFloat, "VEC4", V, kArrayBuffer);
  const int idx = b.add(mesh.indices.data(), mesh.indices.size() * 4, kUnsignedInt, "SCALAR", mesh.indices.size(),
                        kElementArrayBuffer);
  // The bind pose has identity rotations, so each inverse bind matrix is a translation by
  // minus the joint's rest world position (column-major: the translation is elements 12-14).
  std::vector<float> ibm(static_cast<size_t>(J) * 16, 0);
  for (int j = 0; j < J; ++j) {
    float* a = &ibm[static_cast<size_t>(j) * 16];
    a[0] = a[5] = a[10] = a[15] = 1;
    for (int k = 0; k < 3; ++k) a[12 + k] = -rest[j][k];
  }
  const int ibm_acc = b.add(ibm.data(), ibm.size() * 4, kFloat, "MAT4", static_cast<size_t>(J));

  std::vector<float> times(static_cast<size_t>(m.frames));
  for (int f = 0; f < m.frames; ++f) times[f] = static_cast<float>(f / static_cast<double>(m.fps));
  const int time_acc = b.add(times.data(), times.size() * 4, kFloat, "SCALAR", times.size(), 0, json::array({times.front()}),
                             json::array({times.back()}));
  const int root_acc = b.add(m.root_translation.data(), m.root_translation.size() * 4, kFloat, "VEC3",
                             static_cast<size_t>(m.frames));
  const std::vector<float> rot = continuous_rotations(m, J);
  json channels = json::array(), samplers = json::array();
  std::vector<float> track(static_cast<size_t>(m.frames) * 4);
  for (int j = 0; j < J; ++j) {
    for (int f = 0; f < m.frames; ++f)
      std::memcpy(&track[static_cast<size_t>(f) * 4], &rot[(static_cast<size_t>(f) * J + j) * 4], 4 * sizeof(float));
    const int acc = b.add(track.data(), track.size() * 4, kFloat, "VEC4", static_cast<size_t>(m.frames));
    samplers.push_back({{"input", time_acc}, {"output", acc}, {"interpolation", "LINEAR"}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", j}, {"path", "rotation"}}}});
  }
  samplers.push_back({{"input", time_acc}, {"output", root_acc}, {"interpolation", "LINEAR"}});
  channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", 0}, {"path", "translation"}}}});

  json nodes = json::array();
  std::vector<json> kids(static_cast<size_t>(J), json::array());
  for (int j = 1; j < J; ++j) kids[sk.parents[j]].push_back(j);
  json joint_list = json::array();
  for (int j = 0; j < J; ++j) {
    const Vec3 t = j == 0 ? rest_root : sk.offsets[j];
    json n = {{"name", sk.names[j]}, {"translation", {t[0], t[1], t[2]}}};
    if (!kids[j].empty()) n["children"] = kids[j];
    nodes.push_back(n);
    joint_list.push_back(j);
  }
  nodes.push_back({{"name", "mannequin"}, {"mesh", 0}, {"skin", 0}});

  json doc;
  doc["asset"] = {{"version", "2.0"}, {"generator", "m2d"}};
  doc["scene"] = 0;
  doc["scenes"] = json::array({{{"name", "dance"}, {"nodes", {0, J}}}});
  doc["nodes"] = nodes;
  doc["skins"] = json::array({{{"name", "skeleton"}, {"joints", joint_list}, {"inverseBindMatrices", ibm_acc}, {"skeleton", 0}}});
  doc["meshes"] = json::array({{{"name", "mannequin"},
                                {"primitives", json::array({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"JOINTS_0", jnt}, {"WEIGHTS_0", wgt}}},
                                                             {"indices", idx},
                                                             {"material", 0},
                                                             {"mode", 4}}})}}});
  doc["materials"] = json::array({{{"name", "mannequin"},
                                   {"pbrMetallicRoughness",
                                    {{"baseColorFactor", {opt.base_color[0], opt.base_color[1], opt.base_color[2], opt.base_color[3]}},
                                     {"metallicFactor", 0.0},
                                     {"roughnessFactor", 0.8}}}}});
  doc["animations"] = json::array({{{"name", opt.animation_name}, {"channels", channels}, {"samplers", samplers}}});
  while (b.bin.size() % 4) b.bin.push_back('\0');
  doc["buffers"] = json::array({{{"byteLength", b.bin.size()}}});
  doc["bufferViews"] = b.views;
  doc["accessors"] = b.accessors;

  std::string text = doc.dump();
  while (text.size() % 4) text.push_back(' ');  // the JSON chunk is padded with spaces
  std::string out;
  out.reserve(12 + 8 + text.size() + 8 + b.bin.size());
  put_u32(out, kGlbMagic);
  put_u32(out, 2);
  put_u32(out, static_cast<uint32_t>(12 + 8 + text.size() + 8 + b.bin.size()));
  put_u32(out, static_cast<uint32_t>(text.size()));
  put_u32(out, kChunkJson);
  out += text;
  put_u32(out, static_cast<uint32_t>(b.bin.size()));
  put_u32(out, kChunkBin);
  out += b.bin;
  return out;
}

void write_skeleton_glb(const std::string& path, const Skeleton& skeleton, const SkeletonMotion& motion, const GltfOptions& options) {
  std::string bytes;
  try {
    bytes = skeleton_motion_to_glb(skeleton, motion, options);
  } catch (const Error& e) {
    throw Error(e.status(), path + ": " + e.what());
  }
  write_file_atomic(path, bytes);
}

}  // namespace m2d
