// dance/skeleton_ops.h. The retarget's alignment is Kabsch (SVD of the 3x3 cross-covariance
// of unit bone directions, Eigen), with the proper-rotation sign fix.
#include "dance/skeleton_ops.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.h"
#include "dance/library.h"

namespace m2d {
namespace {

Quat quat_conjugate(const Quat& q) { return {-q[0], -q[1], -q[2], q[3]}; }

Quat quat_from_matrix(const Eigen::Matrix3d& r) {
  const Eigen::Quaterniond q(r);
  return quat_normalize({float(q.x()), float(q.y()), float(q.z()), float(q.w())});
}

Quat load_quat(const float* p) { return {p[0], p[1], p[2], p[3]}; }
void store_quat(const Quat& q, float* p) { std::memcpy(p, q.data(), sizeof q); }

std::vector<Vec3> rest_positions(const Skeleton& s) {
  std::vector<Vec3> p(s.names.size());
  for (size_t j = 0; j < p.size(); ++j) {
    const int par = s.parents[j];
    for (int k = 0; k < 3; ++k) p[j][k] = par < 0 ? 0.f : p[par][k] + s.offsets[j][k];
  }
  return p;
}

Eigen::Vector3d ev(const Vec3& v) { return {v[0], v[1], v[2]}; }

// The rotation taking unit vector a onto unit vector b by the shortest arc.
Eigen::Matrix3d shortest_arc(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
}

}  // namespace

SkeletonMotion slice_motion(const SkeletonMotion& m, int joints, int first, int count) {
  if (first < 0 || count < 1 || first + count > m.frames)
    throw Error(Status::bad_argument, "motion: frames [" + std::to_string(first) + ", " + std::to_string(first + count) +
                                          ") are not inside the motion's " + std::to_string(m.frames));
  SkeletonMotion out;
  out.fps = m.fps;
  out.frames = count;
  out.root_translation.assign(m.root_translation.begin() + size_t(first) * 3, m.root_translation.begin() + size_t(first + count) * 3);
  out.rotations.assign(m.rotations.begin() + size_t(first) * joints * 4, m.rotations.begin() + size_t(first + count) * joints * 4);
  return out;
}

void sample_pose(const SkeletonMotion& m, int joints, double seconds, float* root, float* rot) {
  double f = seconds * m.fps;
  f = std::min(std::max(f, 0.0), static_cast<double>(m.frames - 1));
  const int f0 = static_cast<int>(std::floor(f));
  const int f1 = std::min(f0 + 1, m.frames - 1);
  const float w = static_cast<float>(f - f0);
  for (int k = 0; k < 3; ++k) {
    const float a = m.root_translation[size_t(f0) * 3 + k], b = m.root_translation[size_t(f1) * 3 + k];
    root[k] = a + w * (b - a);
  }
  for (int j = 0; j < joints; ++j) {
    const Quat q = w == 0 ? load_quat(m.rotation(f0, j, joints))
                          : quat_slerp(load_quat(m.rotation(f0, j, joints)), load_quat(m.rotation(f1, j, joints)), w);
    store_quat(q, rot + j * 4);
  }
}

SkeletonMotion box_lowpass(const SkeletonMotion& m, int joints, int w) {
  // out[i] = mean of frames i - w/2 .. i + w - 1 - w/2, the ends held (numpy's 'valid'
  // convolution of the edge-padded signal); quaternions averaged on the hemisphere of the
  // window's centre, then normalised (exact enough for the few degrees a window spans).
  SkeletonMotion out = m;
  for (int i = 0; i < m.frames; ++i) {
    double root[3] = {0, 0, 0};
    for (int k = i - w / 2; k <= i + w - 1 - w / 2; ++k) {
      const int f = std::min(std::max(k, 0), m.frames - 1);
      for (int a = 0; a < 3; ++a) root[a] += m.root_translation[size_t(f) * 3 + a];
    }
    for (int a = 0; a < 3; ++a) out.root_translation[size_t(i) * 3 + a] = static_cast<float>(root[a] / w);
    for (int j = 0; j < joints; ++j) {
      const float* c = m.rotation(i, j, joints);
      double q[4] = {0, 0, 0, 0};
      for (int k = i - w / 2; k <= i + w - 1 - w / 2; ++k) {
        const float* r = m.rotation(std::min(std::max(k, 0), m.frames - 1), j, joints);
        const double sign = c[0] * r[0] + c[1] * r[1] + c[2] * r[2] + c[3] * r[3] < 0 ? -1 : 1;
        for (int a = 0; a < 4; ++a) q[a] += sign * r[a];
      }
      store_quat(quat_normalize({float(q[0]), float(q[1]), float(q[2]), float(q[3])}), &out.rotations[(size_t(i) * joints + j) * 4]);
    }
  }
  return out;
}

SkeletonMotion resample_motion(const SkeletonMotion& src, int joints, float dst_fps) {
  if (!(dst_fps > 0)) throw Error(Status::bad_argument, "motion: resample rate must be > 0");
  const int w = static_cast<int>(std::lround(src.fps / dst_fps));
  const SkeletonMotion m = w > 1 ? box_lowpass(src, joints, w) : src;
  const double last = (m.frames - 1) / static_cast<double>(m.fps);
  // A thousandth of a frame of slack: a Frame Time printed as 0.00833333 is 120 fps, not 119.99995.
  const int frames = static_cast<int>(std::floor(last * dst_fps + 1e-3)) + 1;
  SkeletonMotion out;
  out.fps = dst_fps;
  out.frames = frames;
  out.root_translation.resize(size_t(frames) * 3);
  out.rotations.resize(size_t(frames) * joints * 4);
  for (int f = 0; f < frames; ++f)
    sample_pose(m, joints, f / static_cast<double>(dst_fps), &out.root_translation[size_t(f) * 3],
                &out.rotations[size_t(f) * joints * 4]);
  return out;
}

void rotate_motion_yaw(SkeletonMotion& m, int joints, float radians) {
  const Quat q = quat_from_axis_angle({0, 1, 0}, radians);
  for (int f = 0; f < m.frames; ++f) {
    float* t = &m.root_translation[size_t(f) * 3];
    const Vec3 r = quat_rotate(q, {t[0], t[1], t[2]});
    std::memcpy(t, r.data(), sizeof r);
    float* r0 = &m.rotations[size_t(f) * joints * 4];
    store_quat(quat_multiply(q, load_quat(r0)), r0);
  }
}

float facing_yaw(const Vec3& l, const Vec3& r) {
  // up x lateral with lateral = right - left: (0,1,0) x (lx, ly, lz) = (lz, 0, -lx)
  const float lx = r[0] - l[0], lz = r[2] - l[2];
  if (lx == 0 && lz == 0) return 0;
  return std::atan2(lz, -lx);
}

std::vector<int> map_by_name(const Skeleton& src, const Skeleton& dst,
                             const std::vector<std::pair<std::string, std::string>>& aliases) {
  std::vector<int> out(dst.names.size(), -1);
  for (size_t j = 0; j < dst.names.size(); ++j) {
    std::string want = dst.names[j];
    for (const auto& a : aliases)
      if (a.first == want) want = a.second;
    out[j] = want.empty() ? -1 : src.find(want);
  }
  if (out[0] < 0) throw Error(Status::bad_argument, "retarget: the root '" + dst.names[0] + "' has no source joint");
  return out;
}

SkeletonMotion retarget_motion(const Skeleton& src, const SkeletonMotion& m, const Skeleton& dst,
                               const std::vector<int>& source_of) {
  const int js = src.joints(), jd = dst.joints();
  if (static_cast<int>(source_of.size()) != jd || source_of[0] < 0)
    throw Error(Status::bad_argument, "retarget: the joint map must cover every target joint and map the root");
  const std::vector<Vec3> ps = rest_positions(src), pd = rest_positions(dst);
  auto lowest = [](const std::vector<Vec3>& p) {
    float y = p[0][1];
    for (const Vec3& v : p) y = std::min(y, v[1]);
    return y;
  };
  const float hs = ps[source_of[0]][1] - lowest(ps), hd = pd[0][1] - lowest(pd);
  const float scale = hs > 1e-6f && hd > 1e-6f ? hd / hs : 1.f;

  SkeletonMotion out;
  out.fps = m.fps;
  out.frames = m.frames;
  out.root_translation.resize(size_t(m.frames) * 3);
  out.rotations.resize(size_t(m.frames) * jd * 4);
  const bool same = src.names == dst.names && src.parents == dst.parents;
  if (same) {
    out.rotations = m.rotations;
    for (size_t i = 0; i < out.root_translation.size(); ++i) out.root_translation[i] = m.root_translation[i] * scale;
    return out;
  }

  // A_j per mapped target joint: Kabsch over the directions to the first mapped descendant of
  // each child branch (both skeletons' rest poses have identity world rotations).
  std::vector<std::vector<int>> children(jd);
  for (int j = 1; j < jd; ++j) children[dst.parents[j]].push_back(j);
  std::vector<Eigen::Matrix3d> align(jd, Eigen::Matrix3d::Identity());
  for (int j = 0; j < jd; ++j) {
    if (source_of[j] < 0) continue;
    std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> pairs;
    for (int c : children[j]) {
      std::vector<int> todo = {c};
      while (!todo.empty()) {
        const int k = todo.front();
        todo.erase(todo.begin());
        if (source_of[k] >= 0) {
          const Eigen::Vector3d dt = ev(pd[k]) - ev(pd[j]), ds = ev(ps[source_of[k]]) - ev(ps[source_of[j]]);
          if (dt.norm() > 1e-6 && ds.norm() > 1e-6) {
            pairs.emplace_back(dt.normalized(), ds.normalized());
            break;
          }
        }
        for (int g : children[k]) todo.push_back(g);
      }
    }
    if (pairs.empty()) continue;
    bool spread = false;
    for (const auto& pr : pairs) spread = spread || pr.first.cross(pairs[0].first).norm() > 1e-2;
    if (!spread) {
      align[j] = shortest_arc(pairs[0].first, pairs[0].second);
      continue;
    }
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (const auto& pr : pairs) h += pr.first * pr.second.transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
    align[j] = svd.matrixV() * d * svd.matrixU().transpose();
  }
  std::vector<Quat> align_q(jd);
  for (int j = 0; j < jd; ++j) align_q[j] = quat_from_matrix(align[j]);

  std::vector<Quat> ws(js), wd(jd);
  for (int f = 0; f < m.frames; ++f) {
    for (int j = 0; j < js; ++j) {
      const Quat l = load_quat(m.rotation(f, j, js));
      ws[j] = src.parents[j] < 0 ? l : quat_multiply(ws[src.parents[j]], l);
    }
    for (int j = 0; j < jd; ++j) {
      const int p = dst.parents[j];
      wd[j] = source_of[j] >= 0 ? quat_normalize(quat_multiply(ws[source_of[j]], align_q[j])) : (p < 0 ? Quat{0, 0, 0, 1} : wd[p]);
      const Quat local = p < 0 ? wd[j] : quat_normalize(quat_multiply(quat_conjugate(wd[p]), wd[j]));
      store_quat(local, &out.rotations[(size_t(f) * jd + j) * 4]);
    }
    for (int k = 0; k < 3; ++k) out.root_translation[size_t(f) * 3 + k] = m.root_translation[size_t(f) * 3 + k] * scale;
  }
  return out;
}

std::vector<int> find_coco13_joints(const Skeleton& s) {
  static const std::vector<std::vector<const char*>> candidates = {
      {"head", "Head", "HEAD"},
      {"lShldr", "LeftArm", "LeftShoulder", "left_shoulder", "L_Shoulder", "LEFT_SHOULDER"},
      {"rShldr", "RightArm", "RightShoulder", "right_shoulder", "R_Shoulder", "RIGHT_SHOULDER"},
      {"lForeArm", "LeftForeArm", "LeftElbow", "left_elbow", "L_Elbow", "LEFT_ELBOW"},
      {"rForeArm", "RightForeArm", "RightElbow", "right_elbow", "R_Elbow", "RIGHT_ELBOW"},
      {"lHand", "LeftHand", "LeftWrist", "left_wrist", "L_Wrist", "LEFT_WRIST"},
      {"rHand", "RightHand", "RightWrist", "right_wrist", "R_Wrist", "RIGHT_WRIST"},
      {"lThigh", "LeftUpLeg", "LeftHip", "left_hip", "L_Hip", "LEFT_HIP"},
      {"rThigh", "RightUpLeg", "RightHip", "right_hip", "R_Hip", "RIGHT_HIP"},
      {"lShin", "LeftLeg", "LeftKnee", "left_knee", "L_Knee", "LEFT_KNEE"},
      {"rShin", "RightLeg", "RightKnee", "right_knee", "R_Knee", "RIGHT_KNEE"},
      {"lFoot", "LeftFoot", "LeftAnkle", "left_ankle", "L_Ankle", "LEFT_ANKLE"},
      {"rFoot", "RightFoot", "RightAnkle", "right_ankle", "R_Ankle", "RIGHT_ANKLE"}};
  // Names compared after any "prefix:" (Mixamo's "mixamorig:").
  std::vector<std::string> bare;
  for (const std::string& n : s.names) bare.push_back(n.substr(n.find(':') == std::string::npos ? 0 : n.find(':') + 1));
  std::vector<int> out;
  std::string missing;
  for (size_t c = 0; c < candidates.size(); ++c) {
    int found = -1;
    for (const char* name : candidates[c]) {
      auto it = std::find(bare.begin(), bare.end(), name);
      if (it != bare.end()) {
        found = static_cast<int>(it - bare.begin());
        break;
      }
    }
    if (found < 0) missing += (missing.empty() ? "" : ", ") + coco13_joint_names()[c];
    out.push_back(found);
  }
  if (!missing.empty())
    throw Error(Status::bad_argument, "skeleton: no joint found for coco13 " + missing +
                                          " (known names: CMU DAZ/MotionBuilder/3dsMax, Mixamo; give a map with --coco13-map)");
  return out;
}

float rest_body_height(const Skeleton& s, const std::vector<int>& coco) {
  const std::vector<Vec3> p = rest_positions(s);
  return p[coco[0]][1] - std::min(p[coco[11]][1], p[coco[12]][1]);
}

float rest_pelvis_height(const Skeleton& s, const std::vector<int>& coco) {
  const std::vector<Vec3> p = rest_positions(s);
  return 0.5f * (p[coco[7]][1] + p[coco[8]][1]) - std::min(p[coco[11]][1], p[coco[12]][1]);
}

std::vector<float> coco13_positions(const Skeleton& s, const std::vector<int>& coco, const std::vector<float>& fk, int frames,
                                    const std::vector<float>* yaw) {
  const int J = s.joints();
  const float height = std::max(rest_body_height(s, coco), 1e-6f);
  // fk heights are measured from the floor (m2d-library puts the feet's floor at y = 0); the
  // pelvis reference is its rest height above the rest pose's lowest joint.
  const std::vector<Vec3> rest = rest_positions(s);
  float rest_floor = rest[0][1];
  for (const Vec3& v : rest) rest_floor = std::min(rest_floor, v[1]);
  const float pelvis_rest = 0.5f * (rest[coco[7]][1] + rest[coco[8]][1]) - rest_floor;
  std::vector<float> out(size_t(frames) * kCoco13Joints * 3);
  for (int f = 0; f < frames; ++f) {
    const float* p = fk.data() + size_t(f) * J * 3;
    const float px = 0.5f * (p[coco[7] * 3] + p[coco[8] * 3]), pz = 0.5f * (p[coco[7] * 3 + 2] + p[coco[8] * 3 + 2]);
    const float a = yaw ? -(*yaw)[f] : 0.f, c = std::cos(a), sn = std::sin(a);
    for (int k = 0; k < kCoco13Joints; ++k) {
      const float* q = p + coco[k] * 3;
      const float x = q[0] - px, z = q[2] - pz;
      float* o = &out[(size_t(f) * kCoco13Joints + k) * 3];
      o[0] = (c * x + sn * z) / height;
      o[1] = (q[1] - pelvis_rest) / height;
      o[2] = (-sn * x + c * z) / height;
    }
  }
  return out;
}

float floor_height(const Skeleton& s, const std::vector<int>& coco, const std::vector<float>& fk, int frames) {
  const int J = s.joints();
  std::vector<bool> foot(J, false);
  foot[coco[11]] = foot[coco[12]] = true;
  for (int j = 1; j < J; ++j)
    if (foot[s.parents[j]]) foot[j] = true;  // parents come first: every descendant of an ankle
  std::vector<float> lows(frames);
  for (int f = 0; f < frames; ++f) {
    float y = 1e30f;
    for (int j = 0; j < J; ++j)
      if (foot[j]) y = std::min(y, fk[(size_t(f) * J + j) * 3 + 1]);
    lows[f] = y;
  }
  const size_t k = static_cast<size_t>(0.05 * (frames - 1));
  std::nth_element(lows.begin(), lows.begin() + k, lows.end());
  return lows[k];
}

}  // namespace m2d
