// Pictures of a choreography: an SVG timeline (waveform, beats, fragments, phrases and the
// chosen dances) and a self-contained HTML page that plays the song while a stick figure dances
// the assembled motion, highlights the current phrase and lists the top-k alternatives for
// editing. Both are plain text; the caller writes them (atomically).
#pragma once

#include <string>
#include <vector>

#include "dance/choreography.h"
#include "dance/library.h"
#include "dance/motion.h"

namespace m2d {

struct TimelineInput {
  std::vector<float> envelope;     // peak |sample| per bin, in [0, 1]; may be empty
  double envelope_hop = 0.01;      // s per envelope bin
  std::vector<double> fragments;   // coarse structural boundaries (s); may be empty
};

// Width grows with the song (80 px per second, at least 900 px).
std::string render_timeline_svg(const Choreography& c, const DanceLibrary& library, const TimelineInput& input);

struct ViewerInput {
  std::string audio_path;     // the song; embedded as base64 when embed_audio, else referenced
  bool embed_audio = true;
  std::string audio_href;     // used when !embed_audio (relative to the page)
};

// Throws Error(io_error) when the audio must be embedded and cannot be read.
std::string render_viewer_html(const Choreography& c, const DanceLibrary& library, const Motion& motion,
                               const ViewerInput& input);

std::string base64_encode(const std::string& bytes);
// Peak envelope of mono samples: one value per `hop` samples.
std::vector<float> peak_envelope(const std::vector<float>& samples, int hop);

}  // namespace m2d
