// Motion assembly: the chosen dance clips time-warped onto their music phrases' beats and
// joined with a short crossfade. With a version 2 library (rotations) the result is skeletal
// motion (assemble_skeleton_motion): per joint slerp crossfades ending at each boundary, each
// incoming clip's root aligned to the outgoing one (yaw about y and floor-plane translation) in
// the middle of the crossfade. The coco13 joint positions (NPY, a positions-only BVH, the
// orthographic 2D projection the dance-beat detector and the viewer use) come from forward
// kinematics of that motion, or, with a version 1 library, from the stored positions blended
// linearly.
#pragma once

#include <string>
#include <vector>

#include "dance/choreography.h"
#include "dance/library.h"
#include "dance/skeleton.h"

namespace m2d {

struct AssemblyOptions {
  float fps = 30;               // output frame rate, (0, 240]
  float blend_seconds = 0.25f;  // crossfade length at every clip joint, [0, 2]
  // Share of the crossfade after the hand-over, [0, 1]. 0: it ends there, so the incoming
  // clip's first beat (on the hand-over's music beat) plays unblended; 0.5: centred on it.
  // docs/decisions/012-crossfade-before-the-beat.md has the measurements.
  float blend_after = 0;
  // Skeletal motion only. true: a boundary whose crossfade would move the root faster than the
  // clips' own 99th-percentile root step (in the frames next to the hand-over and to the
  // window's middle, at 60 fps) takes the longest of 0.8 and 0.6 x blend_seconds that does not;
  // where neither does, it keeps blend_seconds. false: every crossfade is blend_seconds long.
  bool blend_fit = true;
  // Skeletal motion only. true: each boundary's crossfade is 1, 0.8, 0.6 or 0.4 x blend_seconds,
  // whichever makes the dance's stops (the SPEC §7 detector on the front view of the stretch
  // around the boundary) match the music beats best (on-beat stops minus off-beat ones), among
  // those within the clips' root-step p99 (as blend_fit); ties go to the longest. Where none is
  // within the p99, blend_fit (or blend_seconds) decides.
  bool blend_by_beats = true;
  // true: clip beat i lands on the phrase's music beat i (piecewise linear). false (a
  // baseline): the clip plays at its own speed from the phrase's start, looping its beat span.
  bool time_warp = true;
  // Skeletal motion only. Root motion is kept by default (a game plays it as root motion or
  // extracts it); in_place removes the root's floor-plane translation (x, z) from every frame.
  bool in_place = false;
  // Align each clip's root to the previous one at the boundary (yaw and x, z). false: every
  // clip plays as stored (facing +z, centred), so the dancer jumps and turns at boundaries
  // (the measure m2d-eval compares against).
  bool align_roots = true;
  void validate() const;  // throws Error(bad_argument)
};

struct Motion {
  float fps = 30;
  int frames = 0, joints = 0;
  std::vector<float> positions;  // [frames, joints, 3]: x lateral, y up, z towards the audience
};

// Phrase timing plus the dance chosen for it: enough to assemble, whatever chose it.
struct PhraseChoice {
  std::vector<double> beats;  // music beats of the phrase (first = start)
  double end = 0;             // s, the boundary after the last beat
  int dance = 0;              // library index
  // The first `pickup` beats come before the dance's first beat (a pickup before the first
  // downbeat): they play the dance's last `pickup` beats, time-warped the same way, which hand
  // over to its first beat on beats[pickup] as at a phrase boundary, so the pickup is danced,
  // not held. A pickup as long as the dance or longer is held (its first pose).
  int pickup = 0;
};

std::vector<PhraseChoice> phrase_choices(const Choreography& c);

// Covers [0, duration): before the first phrase the first pose is held, after the last the
// last. A phrase longer than its dance phrase repeats the dance; a shorter one cuts it.
// Throws Error(bad_argument) on an out-of-range dance index or an empty phrase.
Motion assemble_motion(const std::vector<PhraseChoice>& phrases, double duration, const DanceLibrary& library,
                       const AssemblyOptions& options);

// Skeletal assembly of a version 2 library, on the library's skeleton.
struct SkeletalAssembly {
  Skeleton skeleton;               // the library's
  SkeletonMotion motion;           // opt.fps, covering [0, duration); root aligned across clips
  // coco13 positions (docs/dance_library.md convention: pelvis at x = z = 0, body heights),
  // each clip seen from the front as stored (facing +z) and, in a crossfade, the two clips'
  // positions blended linearly as in the version 1 assembly: the view the detector and the
  // pictures use; what assemble_motion returns for a version 2 library.
  Motion positions;
  std::vector<double> boundaries;  // s: where one clip hands over to the next, ascending
  // s, per boundary: the middle of its crossfade (before the boundary by default; the window is
  // cut to the clips' padding), where the blend weight changes fastest.
  std::vector<double> crossfade_middles;
};

// Same timing rules as assemble_motion. Throws Error(unsupported) for a version 1 library and
// Error(bad_argument) as assemble_motion.
SkeletalAssembly assemble_skeleton_motion(const std::vector<PhraseChoice>& phrases, double duration,
                                          const DanceLibrary& library, const AssemblyOptions& options);
// The clip hand-over times assemble_motion / assemble_skeleton_motion use (s, ascending).
std::vector<double> assembly_boundaries(const std::vector<PhraseChoice>& phrases, const DanceLibrary& library,
                                        const AssemblyOptions& options);

// [frames, joints, 2]: orthographic frontal view, x lateral, y up (the library faces the
// audience along +z, so depth is dropped).
std::vector<float> project_2d(const Motion& motion);

void write_motion_npy(const std::string& path, const Motion& motion);      // [frames, joints, 3] f32
void write_motion_2d_npy(const std::string& path, const Motion& motion);   // [frames, joints, 2] f32
// Positions-only BVH (docs/dance_library.md, "BVH output"): root "pelvis" and the 13 joints,
// every joint with Xposition Yposition Zposition channels holding its translation from its
// parent, no rotations; units 1/100 body height.
std::string motion_to_bvh(const Motion& motion, const std::vector<std::string>& joint_names, const std::vector<int>& parents);
void write_motion_bvh(const std::string& path, const Motion& motion, const DanceLibrary& library);
// Reads a [frames, joints, 2 or 3] NPY; 3D input is projected. Throws Error(bad_file).
std::vector<float> read_motion_2d(const std::string& path, int* frames, int* joints);

}  // namespace m2d
