// The release version and the version of every file format m2d reads or writes, in one place
// (docs/formats.md says what each format is). A format's number changes only when a reader of
// the old number would misread the new files; m2d-<tool> --version prints the ones it uses.
#pragma once

#include <initializer_list>
#include <string>

namespace m2d {

// "0.2.0": CMake's project(VERSION), compiled into cmake/m2d_version.cpp.
const char* version_string();

namespace formats {
constexpr int weight_file = 2;    // .m2dw header 'version' (weights_format.md)
constexpr int dance_library = 2;  // library.json 'version' (docs/dance_library.md); 1 still loads
constexpr int choreography = 2;   // <song>.json 'version' (docs/choreography.md); 1 is still read
constexpr int analysis = 1;       // m2d-analyze --json 'version' (docs/formats.md)
constexpr int phrase_jsonl = 1;   // embeddings.jsonl / labelled JSONL lines (docs/training.md)
}  // namespace formats

// One line per format for --version: "weight file (.m2dw) 1".
struct FormatVersion {
  const char* name;
  int version;
};

// "m2d-infer 0.2.0\nfile formats: weight file (.m2dw) 1, dance library (library.json) 1, ..."
// `version`: the library's (a program linked through the C API passes m2d_version()).
inline std::string version_text(const std::string& tool, const std::string& version, std::initializer_list<FormatVersion> used) {
  std::string s = tool + " " + version;
  if (used.size()) {
    s += "\nfile formats:";
    const char* sep = " ";
    for (const FormatVersion& f : used) {
      s += sep + std::string(f.name) + " " + std::to_string(f.version);
      sep = ", ";
    }
  }
  return s;
}

// The formats as --version names them.
inline constexpr FormatVersion kWeightFile{"weight file (.m2dw)", formats::weight_file};
inline constexpr FormatVersion kDanceLibrary{"dance library (library.json)", formats::dance_library};
inline constexpr FormatVersion kChoreography{"choreography JSON", formats::choreography};
inline constexpr FormatVersion kAnalysis{"analysis JSON", formats::analysis};
inline constexpr FormatVersion kPhraseJsonl{"phrase JSONL", formats::phrase_jsonl};
inline constexpr FormatVersion kNpy{"NPY", 1};

}  // namespace m2d
