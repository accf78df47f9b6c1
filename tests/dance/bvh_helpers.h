// Synthetic BVH takes for the motion tests: a 23-joint humanoid (MotionBuilder-style names, so
// the coco13 joints are found by name; centimetres; End Sites on feet, head and hands) whose
// arms swing up and stop on each beat (velocity 0 and an acceleration peak exactly on the
// beats), whose root travels and turns at constant rates. Generated, so no data file is needed.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>
#include <zlib.h>

namespace m2d_test {

struct BvhTake {
  double seconds = 12, fps = 120, period = 0.5, first_beat = 0.6;  // beats every `period` from first_beat
  double travel_x = 0, travel_z = 0;  // root travel, cm/s
  double yaw_rate = 0;                // root turn, degrees/s
  double yaw0 = 0;                    // initial facing, degrees
  double knees = 10;                  // knee bend on the swing, degrees (0: the feet stay planted)
  std::string root_channels = "Xposition Yposition Zposition Zrotation Xrotation Yrotation";
};

inline const char* humanoid_hierarchy() {
  return "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 %s\n"
         "  JOINT LeftUpLeg\n  {\n    OFFSET 10 -5 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "    JOINT LeftLeg\n    {\n      OFFSET 0 -45 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "      JOINT LeftFoot\n      {\n        OFFSET 0 -45 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "        End Site\n        {\n          OFFSET 0 -5 12\n        }\n      }\n    }\n  }\n"
         "  JOINT RightUpLeg\n  {\n    OFFSET -10 -5 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "    JOINT RightLeg\n    {\n      OFFSET 0 -45 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "      JOINT RightFoot\n      {\n        OFFSET 0 -45 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "        End Site\n        {\n          OFFSET 0 -5 12\n        }\n      }\n    }\n  }\n"
         "  JOINT Spine\n  {\n    OFFSET 0 20 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "    JOINT Neck\n    {\n      OFFSET 0 30 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "      JOINT Head\n      {\n        OFFSET 0 10 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "        End Site\n        {\n          OFFSET 0 15 0\n        }\n      }\n    }\n"
         "    JOINT LeftShoulder\n    {\n      OFFSET 5 25 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "      JOINT LeftArm\n      {\n        OFFSET 12 0 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "        JOINT LeftForeArm\n        {\n          OFFSET 28 0 0\n          CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "          JOINT LeftHand\n          {\n            OFFSET 25 0 0\n            CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "            End Site\n            {\n              OFFSET 10 0 0\n            }\n          }\n        }\n      }\n    }\n"
         "    JOINT RightShoulder\n    {\n      OFFSET -5 25 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "      JOINT RightArm\n      {\n        OFFSET -12 0 0\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "        JOINT RightForeArm\n        {\n          OFFSET -28 0 0\n          CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "          JOINT RightHand\n          {\n            OFFSET -25 0 0\n            CHANNELS 3 Zrotation Xrotation Yrotation\n"
         "            End Site\n            {\n              OFFSET -10 0 0\n            }\n          }\n        }\n      }\n    }\n"
         "  }\n}\n";
}
constexpr int kHumanoidJoints = 23;      // with the four End Sites
constexpr int kHumanoidChannels = 57;    // 6 + 17 * 3

// The beat phase s in [0, 1]: 0 -> 1 -> 0 ... with an ease in and out, stopping on each beat.
inline double swing_phase(double t, double first, double period) {
  if (t <= first) return 0;
  const double ph = (t - first) / period;
  const int k = static_cast<int>(std::floor(ph));
  const double e = 0.5 - 0.5 * std::cos(M_PI * (ph - k));
  return k % 2 == 0 ? e : 1 - e;
}

inline std::string humanoid_bvh(const BvhTake& t) {
  char head[8192];
  std::snprintf(head, sizeof head, humanoid_hierarchy(), t.root_channels.c_str());
  std::string out = head;
  const int frames = static_cast<int>(std::floor(t.seconds * t.fps)) + 1;
  char buf[256];
  std::snprintf(buf, sizeof buf, "MOTION\nFrames: %d\nFrame Time: %.8f\n", frames, 1.0 / t.fps);
  out += buf;
  for (int f = 0; f < frames; ++f) {
    const double time = f / t.fps, s = swing_phase(time, t.first_beat, t.period);
    // Root: positions then Z X Y rotations (the channel order above; only yaw is non-zero).
    std::snprintf(buf, sizeof buf, "%.4f 100 %.4f 0 0 %.4f", t.travel_x * time, t.travel_z * time, t.yaw0 + t.yaw_rate * time);
    out += buf;
    for (int j = 0; j < 17; ++j) {
      double z = 0, x = 0;
      if (j == 10) z = -70 + 60 * s;   // LeftArm: raised with s
      if (j == 14) z = 70 - 60 * s;    // RightArm
      if (j == 11) z = 30 * s;         // LeftForeArm bends
      if (j == 1 || j == 4) x = t.knees * s;  // knees
      std::snprintf(buf, sizeof buf, " %.4f %.4f 0", z, x);
      out += buf;
    }
    out += "\n";
  }
  return out;
}

inline std::string gzip_bytes(const std::string& in) {
  z_stream zs;
  std::memset(&zs, 0, sizeof zs);
  deflateInit2(&zs, 6, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  std::string out(deflateBound(&zs, in.size()) + 64, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = static_cast<uInt>(in.size());
  zs.next_out = reinterpret_cast<Bytef*>(&out[0]);
  zs.avail_out = static_cast<uInt>(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

}  // namespace m2d_test
