// BVH output of a skeleton motion (docs/motion_outputs.md): what Blender, MotionBuilder and
// most retargeting tools import.
//
// - ROOT: 6 channels, Xposition Yposition Zposition Zrotation Xrotation Yrotation; every JOINT:
//   exactly 3 channels, Zrotation Xrotation Yrotation (the order of the CMU takes). A joint's
//   local rotation is Rz * Rx * Ry acting on column vectors, angles in degrees.
// - OFFSET: the skeleton's rest offsets; a joint without children ends in an End Site that
//   continues its bone by a quarter of its length (BVH needs one; it adds no joint).
// - Units: metres, as the skeleton. Blender's importer (scale 1, Y up) then gives a figure of
//   human size; a tool that expects centimetres takes scale 100 at import.
// - "Frame Time" is 1 / fps; one line per frame; every number finite (the writer refuses
//   non-finite input instead of writing NaN).
#pragma once

#include <string>

#include "dance/skeleton.h"

namespace m2d {

// Euler angles (radians) of a unit quaternion for the order above: q = Rz(z) Rx(x) Ry(y).
// Returns {z, x, y}. Near x = +-90 degrees (gimbal lock) y is 0 and z carries the rest.
Vec3 quat_to_euler_zxy(const Quat& q);
Quat euler_zxy_to_quat(const Vec3& zxy);

// The whole file as text. Throws Error(bad_argument) naming the frame and joint when the
// skeleton is invalid, the arrays do not match it, fps is not in (0, 1000], or a value is not
// finite; quaternions are normalised (a zero quaternion is refused).
std::string skeleton_motion_to_bvh(const Skeleton& skeleton, const SkeletonMotion& motion);

// Writes skeleton_motion_to_bvh atomically (common/atomic_file.h). Throws as above, or
// Error(io_error) naming `path`.
void write_skeleton_bvh(const std::string& path, const Skeleton& skeleton, const SkeletonMotion& motion);

}  // namespace m2d
