// The dance-phrase library: a folder with library.json and one clip per dance phrase. The format
// is specified in docs/dance_library.md: version 2 stores one skeleton (joint names, parents,
// rest offsets) and per clip a root translation and local joint rotations; version 1 stores 13
// joint positions per frame. Both load; the coco13 positions (the detector's, the metrics' and
// the pictures' input) of a version 2 clip come from forward kinematics. A DanceLibrary is
// immutable after load() and safe to share between threads.
#pragma once

#include <string>
#include <vector>

#include "dance/skeleton.h"
#include "nets/model_config.h"

namespace m2d {

// The 13 COCO-compatible body joints every library clip uses, in this order.
constexpr int kCoco13Joints = 13;
const std::vector<std::string>& coco13_joint_names();
// Parent of each joint in the positions-only hierarchy; -1 = child of the virtual root
// "pelvis" (the midpoint of the hips), which is not one of the 13.
const std::vector<int>& coco13_parents();
// Bones drawn by the stick figure and the SVG, as (joint, joint) pairs; -1 = pelvis.
const std::vector<std::pair<int, int>>& coco13_bones();

struct DanceClip {
  int frames = 0;
  int joints = 0;
  std::vector<float> positions;  // [frames, joints, 3], x lateral, y up, z towards the audience
  const float* frame(int f) const { return positions.data() + static_cast<size_t>(f) * joints * 3; }
};

struct DancePhrase {
  std::string id;      // unique within the library; the model's dance_ids refer to it
  std::string name;    // for people
  std::string style;   // e.g. "salsa", "indian", "modern"
  int beats = 0;       // length in dance beats, >= 1
  std::string clip;    // file name relative to the library folder
  float frame_rate = 0;  // fps of the clip, > 0
  std::string skeleton;  // must equal the library's skeleton name
  // beats + 1 times in seconds from the clip's first frame: the phrase's beats and the end
  // boundary (the beat that starts whatever follows). Strictly increasing, inside the clip.
  std::vector<double> beat_times;
  std::string source;   // where the motion came from (take, frames), free text
  std::string license;  // the license the clip's data is under, free text
  std::string root_file, rotations_file;  // version 2: the clip's two NPY files (relative)
  DanceClip data;       // coco13 positions (version 1: as stored; version 2: from forward kinematics)
  SkeletonMotion motion;  // version 2 only (frames = 0 in a version 1 library): root + local rotations
  double duration() const { return data.frames / static_cast<double>(frame_rate); }
};

class DanceLibrary {
 public:
  // Reads <dir>/library.json and every clip, validating all of it: format and version, required
  // fields and their ranges, duplicate ids, missing or malformed clips, beat times outside the
  // clip. Throws Error(io_error | bad_file) naming the library, the phrase and the rule.
  static DanceLibrary load(const std::string& dir);

  // Throws Error(bad_argument) when the model's K (or its dance_ids, when it has them) does not
  // match this library, with both counts and the first differing id.
  void check_model(const ModelConfig& config, const std::string& model_name) const;

  const std::string& dir() const { return dir_; }
  const std::string& name() const { return name_; }
  uint64_t index_checksum() const { return index_checksum_; }  // XXH64 (seed 0) of library.json's bytes
  const std::string& skeleton() const { return skeleton_; }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  int version() const { return version_; }
  // Version 2: the library's skeleton and, per coco13 joint, its index in that skeleton.
  bool has_rotations() const { return version_ >= 2; }
  const Skeleton& rig() const { return rig_; }
  const std::vector<int>& coco13_joints() const { return coco13_; }
  // Throws Error(unsupported) naming `what` (an output) when the library has no rotations.
  void require_rotations(const std::string& what) const;
  const std::vector<DancePhrase>& phrases() const { return phrases_; }
  int size() const { return static_cast<int>(phrases_.size()); }
  const DancePhrase& phrase(int i) const { return phrases_.at(static_cast<size_t>(i)); }
  int find(const std::string& id) const;  // index, or -1

 private:
  std::string dir_, name_, skeleton_;
  uint64_t index_checksum_ = 0;
  int version_ = 1;
  std::vector<std::string> joint_names_;
  Skeleton rig_;
  std::vector<int> coco13_;
  std::vector<DancePhrase> phrases_;
};

}  // namespace m2d
