// Validation shared by the motion writers (BVH, glTF, viewer): one place for the rules a
// SkeletonMotion must meet before anything is written.
#pragma once

#include <string>

#include "dance/skeleton.h"

namespace m2d {

// Throws Error(bad_argument) prefixed with `what`: the skeleton is invalid, the arrays do not
// match frames x joints, frames < 1, fps not in (0, 1000], a root translation or rotation is
// not finite (naming frame and joint), or a rotation has zero length.
void check_skeleton_motion(const Skeleton& skeleton, const SkeletonMotion& motion, const std::string& what);

// The rotations normalised, and each joint's sign chosen so that consecutive frames lie in the
// same hemisphere (q and -q are one rotation; interpolating keys then takes the short way).
std::vector<float> continuous_rotations(const SkeletonMotion& motion, int joints);

}  // namespace m2d
