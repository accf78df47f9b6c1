// The phrase-embedding JSONL files of docs/training.md: one phrase per line,
//   {"song": "a.wav", "index": 3, "start": 12.5, "end": 17.1, "u": [512 floats]}
// and for labelled phrases also "dance_id" (a string, resolved through the model's
// m2d.model.dance_ids; a class index when the model has none) or "label" (class index), and
// "style" (the dance phrase's style, which M_0 counts by). m2d-embed writes the unlabelled form.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "train/coascent.h"

namespace m2d {
namespace train {

struct PhraseRecord {
  std::string song;
  int64_t index = 0;
  double start = 0, end = 0;   // seconds
  std::vector<float> u;
  std::string dance_id;        // labelled files: as written (or the label as text)
  int32_t label = -1;          // resolved class index
  std::string style;           // may be empty
};

// Reads every line (blank lines skipped). Throws Error(io_error) when unreadable and
// Error(bad_file) naming "<path>:<line>" and the field when a line is not a valid record
// (missing field, wrong type, u of a different width than the first line, non-finite values).
// `labelled`: requires dance_id or label, and resolves it with `dance_ids` (K entries, or empty
// for integer ids); `classes` bounds the index.
std::vector<PhraseRecord> read_phrase_jsonl(const std::string& path, bool labelled,
                                            const std::vector<std::string>& dance_ids, int classes);

// One line (no trailing newline) in the format above, floats with 9 significant digits.
std::string phrase_jsonl_line(const PhraseRecord& r, bool labelled);

// Groups by song (in order of first appearance), sorts each song by index; duplicate
// (song, index) pairs are an Error(bad_file) naming `what`.
PhraseSequences to_sequences(const std::vector<PhraseRecord>& records, const std::string& what);

// The style of each class from labelled records (-1 for classes never seen); a class given two
// different styles is an Error(bad_file). `style_names` receives the distinct names.
std::vector<int32_t> class_styles(const std::vector<PhraseRecord>& records, int classes,
                                  std::vector<std::string>* style_names = nullptr);

}  // namespace train
}  // namespace m2d
