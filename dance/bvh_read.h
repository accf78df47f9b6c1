// BVH (Biovision hierarchy) reader: HIERARCHY and MOTION to a Skeleton + SkeletonMotion
// (dance/skeleton.h). Plain text or gzip (detected by its magic bytes, so .bvh.gz as CMU's
// takes are stored).
//
// What it accepts: one ROOT; JOINT and End Site blocks nested with braces; OFFSET x y z;
// CHANNELS n followed by n of Xposition Yposition Zposition Xrotation Yrotation Zrotation in
// any order (position channels only on the root). Rotation channels are Euler angles in
// degrees whose order is the channel order: "Zrotation Xrotation Yrotation" means
// R = Rz * Rx * Ry acting on column vectors (the convention of BVH's authors, Blender, three.js).
// The root's position is its OFFSET plus its position channels. A joint with fewer than three
// rotation channels keeps the missing axes at 0.
//
// Output: joint names and parents in file order (depth first), offsets and root translation in
// metres (BVH units times `scale`), local rotations as unit quaternions. An End Site becomes a
// leaf joint named "<parent>_end" (identity rotation in every frame) when keep_end_sites is on:
// it carries the length of the last bone (head top, toe tip), which a mesh or a foot-contact
// measure needs; dropping it loses that.
//
// Errors: Error(bad_file) "<file>:<line>: <what>" for a broken hierarchy (unbalanced braces,
// a missing OFFSET or CHANNELS, unknown channels, a second ROOT), a missing MOTION section, a
// bad "Frames:" or "Frame Time:" line, zero frames, a frame line whose value count differs
// from the channels declared, non-numeric, NaN or infinite values, fewer frame lines than
// "Frames:" says. Error(io_error) when the file can't be read; Error(unsupported) for
// position channels on a non-root joint.
#pragma once

#include <string>
#include <vector>

#include "dance/skeleton.h"

namespace m2d {

// Metres per BVH unit of the CMU motion-capture database's own releases: its ASF files say
// "length 0.45", i.e. one unit is 1/0.45 inch = 0.0254 / 0.45 m.
constexpr float kCmuMetresPerUnit = 0.0254f / 0.45f;

struct BvhReadOptions {
  float scale = 0.01f;         // metres per BVH unit, > 0 (0.01: centimetres, most exporters)
  bool keep_end_sites = true;  // End Sites as leaf joints "<parent>_end"
};

struct BvhClip {
  Skeleton skeleton;
  SkeletonMotion motion;           // motion.fps = 1 / frame_time
  double frame_time = 0;           // s, as the file says
  std::vector<std::string> root_channels;  // the root's channel names, in file order
};

// `name` appears in error messages (the file's path).
BvhClip parse_bvh(const std::string& text, const std::string& name, const BvhReadOptions& options = {});
// Reads `path`, inflating it when it is gzip. Throws as above.
BvhClip read_bvh(const std::string& path, const BvhReadOptions& options = {});

// Euler angles (degrees) in the given axis order (0 = x, 1 = y, 2 = z), composed left to right.
Quat quat_from_euler(const int* axes, const float* degrees, int count);

}  // namespace m2d
