// The 3D viewer: one self-contained HTML page (three.js inlined, the song embedded or linked)
// in which the skinned mannequin of dance/mannequin.h dances the assembled motion on a floor,
// with an orbit camera (drag to turn, wheel to zoom), the dance count (1-8) of the current
// beat, the phrase list with each phrase's top-k alternatives, and a download of the edited
// choreography. Picking an alternative re-renders that phrase with the alternative's clip,
// time-warped onto the phrase's music beats the way assemble_motion does it (clip beat i on
// music beat i, piecewise linear, the clip repeated when the phrase has more beats), starting
// where the dancer stood and facing where it faced when the phrase began, crossfaded over
// 0.2 s at the phrase's edges.
//
// Embedded data (docs/motion_outputs.md, "Viewer"): rotations as int16 (q x 32767), root
// translations and the mesh as float32, all base64; clips above `max_clip_fps` are thinned
// to it. Test hook: window.m2dViewer.poseAt(t) returns the joints' world positions at t s.
#pragma once

#include <string>
#include <vector>

#include "dance/choreography.h"
#include "dance/render.h"
#include "dance/skeleton.h"

namespace m2d {

// One dance phrase's motion, as the viewer needs it to re-render a phrase that picks it.
struct ViewerClip {
  std::string dance_id;            // the library's id, as in the choreography's alternatives
  SkeletonMotion motion;           // on the scene's skeleton, at the clip's own fps
  std::vector<double> beat_times;  // beats + 1 times, s from the clip's first frame (DancePhrase)
};

struct ViewerScene {
  Skeleton skeleton;
  SkeletonMotion motion;           // the assembled dance, frame 0 at t = 0 s of the song
  Choreography choreography;       // phrases, beats and alternatives (beat_positions when present)
  std::vector<ViewerClip> clips;   // every dance that can be picked; one missing only disables it
  float max_clip_fps = 30;         // clips above this rate are thinned to about it; 0 keeps all
};

// Throws Error(bad_argument) when the skeleton or a motion is invalid (check_skeleton_motion)
// or a clip's beat times are not increasing inside the clip; Error(io_error) when the audio
// must be embedded and cannot be read.
std::string render_viewer_3d_html(const ViewerScene& scene, const ViewerInput& audio);

}  // namespace m2d
