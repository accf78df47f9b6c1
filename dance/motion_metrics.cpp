// dance/motion_metrics.h.
#include "dance/motion_metrics.h"

#include <algorithm>
#include <cmath>

#include "dance/skeleton_ops.h"

namespace m2d {

std::vector<double> root_speeds(const SkeletonMotion& m) {
  std::vector<double> out;
  for (int f = 1; f < m.frames; ++f) {
    double d = 0;
    for (int k = 0; k < 3; ++k) {
      const double x = double(m.root_translation[size_t(f) * 3 + k]) - m.root_translation[size_t(f - 1) * 3 + k];
      d += x * x;
    }
    out.push_back(std::sqrt(d) * m.fps);
  }
  return out;
}

std::vector<double> velocity_jumps(const std::vector<float>& fk, int frames, int joints, float fps) {
  std::vector<double> out;
  for (int f = 1; f + 1 < frames; ++f) {
    double sum = 0;
    for (int j = 0; j < joints; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) {
        const size_t i = (size_t(f) * joints + j) * 3 + k, step = size_t(joints) * 3;
        const double x = double(fk[i + step]) - 2.0 * fk[i] + fk[i - step];
        d += x * x;
      }
      sum += std::sqrt(d);
    }
    out.push_back(sum / joints * fps);
  }
  return out;
}

std::vector<double> turn_rates(const std::vector<float>& fk, int frames, int joints, int l, int r, float fps) {
  auto yaw = [&](int f) {
    const float* p = fk.data() + size_t(f) * joints * 3;
    return facing_yaw({p[l * 3], p[l * 3 + 1], p[l * 3 + 2]}, {p[r * 3], p[r * 3 + 1], p[r * 3 + 2]});
  };
  std::vector<double> out;
  for (int f = 1; f < frames; ++f)
    out.push_back(std::fabs(std::remainder(double(yaw(f)) - yaw(f - 1), 2 * M_PI)) * 180 / M_PI * fps);
  return out;
}

FootSkate foot_skate(const Skeleton& s, const std::vector<int>& coco, const std::vector<float>& fk, int frames, float fps,
                     const FootContactConfig& c) {
  FootSkate out;
  if (frames < 3) return out;
  const int J = s.joints();
  std::vector<bool> foot(J, false);
  foot[coco[11]] = foot[coco[12]] = true;
  for (int j = 1; j < J; ++j)
    if (foot[s.parents[j]]) foot[j] = true;
  const float floor = floor_height(s, coco, fk, frames);
  double speed_sum = 0;
  int skating = 0;
  for (int j = 0; j < J; ++j) {
    if (!foot[j]) continue;
    for (int f = 1; f + 1 < frames; ++f) {
      const float* a = &fk[(size_t(f - 1) * J + j) * 3];
      const float* p = &fk[(size_t(f) * J + j) * 3];
      const float* b = &fk[(size_t(f + 1) * J + j) * 3];
      ++out.foot_frames;
      const double vy = (b[1] - a[1]) * 0.5 * fps;
      if (p[1] - floor > c.contact_height || std::fabs(vy) > c.contact_vertical_speed) continue;
      const double vx = (b[0] - a[0]) * 0.5 * fps, vz = (b[2] - a[2]) * 0.5 * fps;
      const double v = std::sqrt(vx * vx + vz * vz);
      ++out.contact_frames;
      speed_sum += v;
      if (v > c.skate_speed) ++skating;
    }
  }
  out.contact_share = out.foot_frames ? double(out.contact_frames) / out.foot_frames : 0;
  out.mean_speed = out.contact_frames ? speed_sum / out.contact_frames : 0;
  out.skating_share = out.contact_frames ? double(skating) / out.contact_frames : 0;
  return out;
}

FootSkate combine(const std::vector<FootSkate>& parts) {
  FootSkate out;
  double speed = 0, skating = 0;
  for (const FootSkate& p : parts) {
    out.foot_frames += p.foot_frames;
    out.contact_frames += p.contact_frames;
    speed += p.mean_speed * p.contact_frames;
    skating += p.skating_share * p.contact_frames;
  }
  out.contact_share = out.foot_frames ? double(out.contact_frames) / out.foot_frames : 0;
  out.mean_speed = out.contact_frames ? speed / out.contact_frames : 0;
  out.skating_share = out.contact_frames ? skating / out.contact_frames : 0;
  return out;
}

Spread spread(std::vector<double> v) {
  Spread s;
  s.count = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) {
    const double pos = p * (v.size() - 1);
    const size_t i = static_cast<size_t>(pos);
    return i + 1 < v.size() ? v[i] + (pos - i) * (v[i + 1] - v[i]) : v.back();
  };
  s.p50 = q(0.5);
  s.p99 = q(0.99);
  s.max = v.back();
  return s;
}

}  // namespace m2d
