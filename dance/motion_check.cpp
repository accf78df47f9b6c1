// The checks of dance/motion_check.h.
#include "dance/motion_check.h"

#include <cmath>
#include <vector>

#include "common/error.h"

namespace m2d {

void check_skeleton_motion(const Skeleton& s, const SkeletonMotion& m, const std::string& what) {
  try {
    s.validate();
  } catch (const Error& e) {
    throw Error(e.status(), what + ": " + e.what());
  }
  const int J = s.joints();
  if (m.frames < 1) throw Error(Status::bad_argument, what + ": the motion has " + std::to_string(m.frames) + " frames; at least 1 needed");
  if (!(m.fps > 0 && m.fps <= 1000))
    throw Error(Status::bad_argument, what + ": fps " + std::to_string(m.fps) + " is not within (0, 1000]");
  if (m.root_translation.size() != static_cast<size_t>(m.frames) * 3 ||
      m.rotations.size() != static_cast<size_t>(m.frames) * J * 4)
    throw Error(Status::bad_argument, what + ": motion arrays (" + std::to_string(m.root_translation.size()) + " root values, " +
                                          std::to_string(m.rotations.size()) + " rotation values) do not match " +
                                          std::to_string(m.frames) + " frames x " + std::to_string(J) + " joints");
  for (int f = 0; f < m.frames; ++f) {
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(m.root_translation[static_cast<size_t>(f) * 3 + k]))
        throw Error(Status::bad_argument, what + ": frame " + std::to_string(f) + ": the root translation is not finite");
    for (int j = 0; j < J; ++j) {
      const float* q = m.rotation(f, j, J);
      double n = 0;
      for (int k = 0; k < 4; ++k) {
        if (!std::isfinite(q[k]))
          throw Error(Status::bad_argument, what + ": frame " + std::to_string(f) + ", joint '" + s.names[j] + "': rotation is not finite");
        n += double(q[k]) * q[k];
      }
      if (!(n > 1e-12))
        throw Error(Status::bad_argument, what + ": frame " + std::to_string(f) + ", joint '" + s.names[j] + "': zero quaternion");
    }
  }
}

std::vector<float> continuous_rotations(const SkeletonMotion& m, int J) {
  std::vector<float> out(m.rotations.size());
  for (int f = 0; f < m.frames; ++f)
    for (int j = 0; j < J; ++j) {
      const float* r = m.rotation(f, j, J);
      Quat q = quat_normalize({r[0], r[1], r[2], r[3]});
      float* o = out.data() + (static_cast<size_t>(f) * J + j) * 4;
      if (f > 0) {
        const float* prev = o - static_cast<size_t>(J) * 4;
        if (prev[0] * q[0] + prev[1] * q[1] + prev[2] * q[2] + prev[3] * q[3] < 0)
          for (float& v : q) v = -v;
      }
      for (int k = 0; k < 4; ++k) o[k] = q[k];
    }
  return out;
}

}  // namespace m2d
