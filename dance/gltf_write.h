// glTF 2.0 binary (.glb) output of a skeleton motion (docs/motion_outputs.md): what Blender,
// Godot, Unity (with glTFast or UniGLTF) and Unreal (Interchange) import as a rigged,
// animated character.
//
// - Nodes 0 .. J-1 are the joints, in the skeleton's order and with its names, each with its
//   rest offset as translation (the root: rest_root_translation(), standing on the floor);
//   node J is the mesh. One skin: every joint, inverse bind matrices of the bind pose.
// - The mesh is the procedural mannequin of dance/mannequin.h (one box per bone, weight 1).
// - One animation ("dance"): a rotation channel for every joint and a translation channel for
//   the root, LINEAR samplers, key times f / fps seconds. Quaternions are normalised and kept
//   in one hemisphere from key to key.
// - Written with nlohmann-json and a hand-laid binary chunk (docs/motion_outputs.md, "Decisions").
// - Metres, y up, the dancer faces +z: glTF's own conventions, so no axis conversion.
#pragma once

#include <string>

#include "dance/skeleton.h"

namespace m2d {

struct GltfOptions {
  std::string animation_name = "dance";
  float base_color[4] = {0.85f, 0.55f, 0.25f, 1};  // the mannequin's material, linear RGBA
};

// The .glb bytes. Throws Error(bad_argument) as check_skeleton_motion (dance/motion_check.h).
std::string skeleton_motion_to_glb(const Skeleton& skeleton, const SkeletonMotion& motion, const GltfOptions& options = {});

// Writes skeleton_motion_to_glb atomically. Throws as above (prefixed with `path`), or
// Error(io_error) naming `path`.
void write_skeleton_glb(const std::string& path, const Skeleton& skeleton, const SkeletonMotion& motion,
                        const GltfOptions& options = {});

}  // namespace m2d
