// Building a version 2 dance library from BVH takes (what m2d-library import does): read,
// cut the take's ends, resample, retarget onto the library's skeleton, put the floor at y = 0,
// find the dance beats (SPEC §7 detector) or take them from a file, cut runs of regular beats
// into phrases of whole bars, and store each phrase facing +z as two NPY files. The folder is
// written next to the target and renamed over it, so a failure leaves the old library as it was.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "dance/bvh_read.h"

namespace m2d {

struct TakeImport {
  std::string bvh_path;
  std::string id;           // phrase ids are "<id>-NN"; default: the file's stem
  std::string name;         // phrase names are "<name> #n"; default: the id
  std::string style;        // required
  std::string license = "see LICENSE.md";
  std::string source;       // free text; default: the file name
  float bvh_scale = kCmuMetresPerUnit;  // metres per BVH unit (dance/bvh_read.h)
  float source_fps = 0;     // overrides the file's Frame Time when > 0 (else 1 / Frame Time, rounded
                            // to a whole rate when within 0.1 % of one)
  int skip_frames = 0;      // dropped at the start (a converter's T-pose), >= 0
  double trim_seconds = 0.5;  // dropped at each end after skip, >= 0
  bool have_beats = false;  // beats given: seconds from the first frame kept (after skip and trim)
  std::vector<double> beats;
  // Library joint -> take joint, where the names differ ("" = the library joint follows nothing).
  std::vector<std::pair<std::string, std::string>> joint_map;
};

struct LibraryImportOptions {
  float fps = 30;           // clip frame rate, (0, 240]
  int phrase_beats = 8;     // beats per phrase, [4, 16]; a remainder of >= 4 beats is its own phrase
  // Creating a library (only then): its name, the skeleton's name, joints of the first take to
  // leave out (with their subtrees; exact names), and the skeleton's height (rest pose, lowest to
  // highest joint, metres) when > 0 (else the take's units times bvh_scale).
  std::string library_name = "m2d dance library";
  std::string skeleton_name;
  std::vector<std::string> drop_joints;
  float height = 0;
  bool float16 = true;      // rotations stored as float16 (root translation is always float32)
};

struct ImportReport {
  std::string id;
  double seconds = 0;
  int beats = 0, phrases = 0;
  double median_interval = 0;
};

// Imports the takes into the library folder `dir` (created when missing). Throws Error naming
// the take and the rule; on any failure `dir` is unchanged.
std::vector<ImportReport> import_takes(const std::string& dir, const std::vector<TakeImport>& takes,
                                       const LibraryImportOptions& options);

// The phrase cutter: runs of regular beats (each interval within [0.4, 2.2] x the median) cut
// into phrases of phrase_beats beats; a remainder of >= 4 beats is a phrase of its own, a
// shorter one is absorbed when the phrase stays <= 16 beats. Each phrase: its beats and the end
// boundary (phrase length + 1 times).
std::vector<std::vector<double>> cut_dance_phrases(const std::vector<double>& beats, int phrase_beats);

// Beat times from a JSON file: an array of seconds or an object with "beats". Throws Error.
std::vector<double> read_beat_file(const std::string& path);

}  // namespace m2d
