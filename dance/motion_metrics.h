// Continuity and foot-contact measures of skeletal motion (m2d-eval): the root's step and the
// joints' velocity change from frame to frame (a jump at a clip boundary shows as an outlier
// against the same measure inside the clips), the facing's turn rate, and foot skate.
// All in SI units per second, so motions at different frame rates compare.
#pragma once

#include <vector>

#include "dance/skeleton.h"

namespace m2d {

// Per frame f >= 1: |root(f) - root(f-1)| * fps, m/s. [frames - 1]
std::vector<double> root_speeds(const SkeletonMotion& m);
// Per frame 1 <= f < frames - 1: the mean over joints of |p(f+1) - 2 p(f) + p(f-1)| * fps, i.e.
// how much each joint's velocity changes in one frame, m/s. `fk` [frames, joints, 3]. [frames - 2]
std::vector<double> velocity_jumps(const std::vector<float>& fk, int frames, int joints, float fps);
// Per frame f >= 1: |facing(f) - facing(f-1)| * fps in degrees/s, the facing from the two hip
// joints (dance/skeleton_ops.h facing_yaw). [frames - 1]
std::vector<double> turn_rates(const std::vector<float>& fk, int frames, int joints, int left_hip, int right_hip, float fps);

struct FootContactConfig {
  float contact_height = 0.05f;    // m above the floor (the motion's 5th-percentile foot height)
  float contact_vertical_speed = 0.3f;  // m/s: a foot moving up or down faster is lifting or landing
  float skate_speed = 0.2f;        // m/s horizontal: a contact frame faster than this skates
};

struct FootSkate {
  int foot_frames = 0;       // frames x foot points examined
  int contact_frames = 0;    // of them, in contact with the floor
  double contact_share = 0;  // contact_frames / foot_frames
  double mean_speed = 0;     // m/s: mean horizontal speed of the foot points while in contact
  double skating_share = 0;  // of the contact frames, those faster than skate_speed
};

// Foot points: the two ankles (coco13 indices 11, 12 of `coco13`) and every joint below them
// (toes, foot End Sites), each judged on its own. Speeds by central differences.
FootSkate foot_skate(const Skeleton& skeleton, const std::vector<int>& coco13, const std::vector<float>& fk, int frames,
                     float fps, const FootContactConfig& config = {});
// Sums foot_frames/contact_frames and weights the means by them.
FootSkate combine(const std::vector<FootSkate>& parts);

struct Spread {
  int count = 0;
  double p50 = 0, p99 = 0, max = 0;
};
Spread spread(std::vector<double> values);  // linear-interpolated percentiles, as numpy

}  // namespace m2d
