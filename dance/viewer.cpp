// The 3D viewer page of dance/viewer.h: fills dance/viewer/viewer.html (compiled in by
// dance/CMakeLists.txt, as is three.js) with the scene's data.
#include "dance/viewer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/mannequin.h"
#include "dance/motion_check.h"

extern const char m2d_viewer_template[];
extern const size_t m2d_viewer_template_size;
extern const char m2d_viewer_three[];
extern const size_t m2d_viewer_three_size;

namespace m2d {
namespace {

using nlohmann::json;

template <class T>
std::string b64(const std::vector<T>& v) {
  return base64_encode(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T)));
}

// Every `stride`-th frame of the motion (stride 1: all of it).
SkeletonMotion thin(const SkeletonMotion& m, int joints, int stride) {
  if (stride <= 1) return m;
  SkeletonMotion out;
  out.fps = m.fps / stride;
  out.frames = (m.frames + stride - 1) / stride;
  for (int f = 0; f < m.frames; f += stride) {
    out.root_translation.insert(out.root_translation.end(), m.root_translation.begin() + f * 3, m.root_translation.begin() + f * 3 + 3);
    const float* r = m.rotation(f, 0, joints);
    out.rotations.insert(out.rotations.end(), r, r + static_cast<size_t>(joints) * 4);
  }
  return out;
}

json motion_json(const SkeletonMotion& m, int joints) {
  const std::vector<float> rot = continuous_rotations(m, joints);
  std::vector<int16_t> q(rot.size());
  for (size_t i = 0; i < rot.size(); ++i) q[i] = static_cast<int16_t>(std::lround(std::clamp(rot[i], -1.f, 1.f) * 32767));
  return {{"fps", m.fps}, {"frames", m.frames}, {"root", b64(m.root_translation)}, {"rot", b64(q)}};
}

// Copies the template, replacing each @@M2D_NAME@@ token by values[NAME] in one pass, so that
// no inserted text (a song called "@@M2D_DATA@@") is searched for tokens again.
std::string fill(const std::string& page, const std::map<std::string, std::string>& values) {
  std::string out;
  size_t at = 0;
  for (size_t t; (t = page.find("@@M2D_", at)) != std::string::npos;) {
    const size_t end = page.find("@@", t + 6);
    const auto v = end == std::string::npos ? values.end() : values.find(page.substr(t + 6, end - t - 6));
    if (v == values.end()) {  // not a token of ours (a comment naming them): keep it as it is
      out.append(page, at, t + 6 - at);
      at = t + 6;
      continue;
    }
    out.append(page, at, t - at);
    out += v->second;
    at = end + 2;
  }
  out.append(page, at, std::string::npos);
  return out;
}

}  // namespace

std::string render_viewer_3d_html(const ViewerScene& scene, const ViewerInput& audio) {
  const Skeleton& sk = scene.skeleton;
  check_skeleton_motion(sk, scene.motion, "viewer: the assembled motion");
  const int J = sk.joints();
  json data;
  data["song"] = scene.choreography.song;
  json skel = {{"names", sk.names}, {"parents", sk.parents}};
  json offsets = json::array();
  for (const Vec3& o : sk.offsets) offsets.push_back({o[0], o[1], o[2]});
  skel["offsets"] = offsets;
  const Vec3 rest_root = rest_root_translation(sk);
  skel["rest_root"] = {rest_root[0], rest_root[1], rest_root[2]};
  data["skeleton"] = skel;
  const MannequinMesh mesh = build_mannequin(sk, rest_root);
  data["mesh"] = {{"positions", b64(mesh.positions)}, {"normals", b64(mesh.normals)}, {"joints", b64(mesh.joints)},
                  {"indices", b64(mesh.indices)}};
  data["motion"] = motion_json(scene.motion, J);
  json clips = json::object();
  for (const ViewerClip& c : scene.clips) {
    const std::string what = "viewer: clip '" + c.dance_id + "'";
    check_skeleton_motion(sk, c.motion, what);
    const double length = c.motion.frames / static_cast<double>(c.motion.fps);
    if (c.beat_times.size() < 2)
      throw Error(Status::bad_argument, what + ": " + std::to_string(c.beat_times.size()) + " beat times; at least 2 (a beat and the end)");
    for (size_t i = 0; i < c.beat_times.size(); ++i)
      if (!std::isfinite(c.beat_times[i]) || (i > 0 && !(c.beat_times[i] > c.beat_times[i - 1])) || c.beat_times[i] < 0 ||
          c.beat_times[i] > length + 1e-6)
        throw Error(Status::bad_argument, what + ": beat time " + std::to_string(i) + " (" + std::to_string(c.beat_times[i]) +
                                              " s) is not increasing inside the clip's " + std::to_string(length) + " s");
    const int stride = scene.max_clip_fps > 0 ? std::max(1, static_cast<int>(std::floor(c.motion.fps / scene.max_clip_fps + 0.5))) : 1;
    json cj = motion_json(thin(c.motion, J, stride), J);
    cj["beat_times"] = c.beat_times;
    clips[c.dance_id] = cj;
  }
  data["clips"] = clips;
  data["choreography"] = json::parse(choreography_to_json(scene.choreography));
  if (audio.embed_audio) {
    std::string mime = "audio/wav";
    const std::string ext = audio.audio_path.substr(audio.audio_path.find_last_of('.') + 1);
    if (ext == "ogg" || ext == "oga") mime = "audio/ogg";
    else if (ext == "mp3") mime = "audio/mpeg";
    else if (ext == "flac") mime = "audio/flac";
    data["audio"] = "data:" + mime + ";base64," + base64_encode(read_file(audio.audio_path));
  } else {
    data["audio"] = audio.audio_href;
  }
  std::string payload = data.dump();
  // Inside a <script>, "</script" or "<!--" in a name would change how the page parses; JSON
  // has '<' only inside strings, where \u003c is the same character.
  std::string escaped;
  escaped.reserve(payload.size());
  for (char ch : payload) {
    if (ch == '<') escaped += "\\u003c";
    else escaped += ch;
  }
  const std::string page(m2d_viewer_template, m2d_viewer_template_size);
  return fill(page, {{"DATA", escaped}, {"THREE", std::string(m2d_viewer_three, m2d_viewer_three_size)}});
}

}  // namespace m2d
