// Operations on skeletal motion (dance/skeleton.h) that importing and assembling need:
// cutting and resampling, turning about the up axis, retargeting onto another skeleton, and the
// 13 COCO joints the dance-beat detector, the metrics and the pictures use.
// Conventions as skeleton.h: y up, the dancer faces +z, metres, quaternions x y z w.
#pragma once

#include <string>
#include <vector>

#include "dance/skeleton.h"

namespace m2d {

// Frames [first, first + count) of `m`. Throws Error(bad_argument) when out of range.
SkeletonMotion slice_motion(const SkeletonMotion& m, int joints, int first, int count);

// Samples `m` at dst_fps: frame k is source time k / dst_fps, for every k with that time
// inside the source; root translation linear, rotations slerp between neighbouring frames.
// Going down by a factor w = round(src / dst) >= 2, a box low-pass of w frames comes first
// (quaternions averaged on one hemisphere and normalised), so that the sampling doesn't alias.
SkeletonMotion resample_motion(const SkeletonMotion& m, int joints, float dst_fps);

// Samples one pose at source time `seconds` (clamped to the motion): root [3], rotations [J*4].
void sample_pose(const SkeletonMotion& m, int joints, double seconds, float* root, float* rotations);

// The rotation about +y by `radians` applied to the whole motion (root rotation and root
// translation), i.e. the motion seen turned by that yaw.
void rotate_motion_yaw(SkeletonMotion& m, int joints, float radians);

// The yaw (radians, atan2(x, z)) of the horizontal facing of a body whose hips are at `left`
// and `right`: facing = up x (right - left), the dancer's +z. NaN-free: 0 for coincident hips.
float facing_yaw(const Vec3& left_hip, const Vec3& right_hip);

// Retargeting: motion of `src` played on `dst`. source_of[j] is the src joint that dst joint j
// follows, or -1 (then j keeps its rest pose relative to its parent). Joints are matched in
// world space after a rest-pose alignment: dst world rotation = src world rotation * A_j, A_j
// the rotation taking dst's rest bone directions onto src's (Kabsch over j's child bones); an
// identical hierarchy (same names and parents) copies the local rotations instead. The root
// translation is scaled by the ratio of the skeletons' rest hip heights.
SkeletonMotion retarget_motion(const Skeleton& src, const SkeletonMotion& m, const Skeleton& dst,
                               const std::vector<int>& source_of);
// source_of by joint name (dst names looked up in src); `aliases` maps dst names to src names
// where they differ. Throws Error(bad_argument) when the root is unmapped.
std::vector<int> map_by_name(const Skeleton& src, const Skeleton& dst,
                             const std::vector<std::pair<std::string, std::string>>& aliases = {});

// The 13 COCO joints (dance/library.h coco13_joint_names) in a skeleton: their indices, found by
// the names of the common conventions (CMU's DAZ, MotionBuilder and 3dsMax releases, Mixamo,
// SMPL-like). Throws Error(bad_argument) naming the joints it cannot find.
std::vector<int> find_coco13_joints(const Skeleton& skeleton);

// The body height used to normalise coco13 positions: head joint to the lower ankle in the
// rest pose, metres.
float rest_body_height(const Skeleton& skeleton, const std::vector<int>& coco13);
float rest_pelvis_height(const Skeleton& skeleton, const std::vector<int>& coco13);  // above the lower ankle

// [frames, 13, 3] in the positions-only convention of docs/dance_library.md: per frame the
// pelvis (hip midpoint) moved to x = z = 0, y relative to the rest pelvis height, divided by
// the rest body height, and turned by -yaw[f] about y when `yaw` is given ([frames] radians).
std::vector<float> coco13_positions(const Skeleton& skeleton, const std::vector<int>& coco13, const std::vector<float>& fk,
                                    int frames, const std::vector<float>* yaw = nullptr);

// Lowest height (y, metres) the feet reach: the 5th percentile over frames of the lowest of
// the coco13 ankles and every leaf joint below the knees (toes, foot End Sites).
float floor_height(const Skeleton& skeleton, const std::vector<int>& coco13, const std::vector<float>& fk, int frames);

}  // namespace m2d
