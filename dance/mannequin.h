// A procedural mannequin for a skeleton: one tapered box per bone (parent joint -> child
// joint), a small cube on every leaf joint (hands, feet, fingers) and a head-sized one on the
// joint named "head" (any case; without one, on a leaf whose bone points up); a joint left
// without geometry (all its bones of zero length) gets a small cube of its own. Every vertex
// follows exactly one joint with weight 1. The GLB writer (dance/gltf_write.h) and the 3D
// viewer (dance/viewer.h) skin it to the skeleton, so both show the same figure.
//
// The mesh is built in the bind pose: every rotation identity, the root at `rest_root`
// (rest_root_translation() stands the figure on the floor, y = 0). Metres, y up, facing +z.
#pragma once

#include <cstdint>
#include <vector>

#include "dance/skeleton.h"

namespace m2d {

struct MannequinMesh {
  std::vector<float> positions;   // [vertices, 3] bind-pose positions, metres
  std::vector<float> normals;     // [vertices, 3] unit, flat per box face
  std::vector<uint16_t> joints;   // [vertices] the joint each vertex follows (weight 1)
  std::vector<uint32_t> indices;  // [triangles, 3] counter-clockwise seen from outside
  int vertices() const { return static_cast<int>(joints.size()); }
};

// World positions of every joint in the bind pose (identity rotations, root at `rest_root`).
std::vector<Vec3> rest_world_positions(const Skeleton& skeleton, const Vec3& rest_root);

// The root translation that puts the bind pose's lowest joint on the floor (y = 0), x = z = 0.
Vec3 rest_root_translation(const Skeleton& skeleton);

// Throws Error(bad_argument) when the skeleton is invalid (Skeleton::validate) or has more
// joints than a 16-bit joint index holds.
MannequinMesh build_mannequin(const Skeleton& skeleton, const Vec3& rest_root);

}  // namespace m2d
