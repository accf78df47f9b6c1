// The choreography: what m2d-infer writes per song (SPEC §5), one JSON file. The schema is
// docs/choreography.schema.json and the field reference docs/choreography.md. Times in seconds
// from the start of the song.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dance/decode.h"

namespace m2d {

struct ChoreographyAlternative {
  std::string dance_id;
  std::string dance_name;
  float probability = 0;
};

struct ChoreographyPhrase {
  double start = 0, end = 0;      // s; end = start of the next phrase (or the song's last beat span)
  std::vector<double> beats;      // the music beats inside [start, end), first == start
  int dance_index = 0;            // index into the library / the model's K
  std::string dance_id, dance_name;
  int dance_beats = 0;            // the dance phrase's own length in beats
  float probability = 0;          // the model's probability of the chosen dance
  std::vector<ChoreographyAlternative> alternatives;  // top-k, descending
  int bars = 0;                   // downbeats among the beats (m2d tracker; 0 and absent with librosa's)
  std::vector<int> beat_positions;  // per beat its place in the bar, 1..meter (m2d tracker; else empty)
};

// How a choreography names the model and the library it was made with: no path of the machine
// that made it, so the file means the same wherever it is read (docs/choreography.md).
struct ArtifactRef {
  std::string id;        // model: m2d.model.id; library: library.json's "name" (else the folder's name)
  std::string file;      // base name only: "demo.m2dw", "demo_library"
  std::string checksum;  // "xxh64:<16 hex digits>": the weight file's own trailer checksum; over library.json
};

// "xxh64:<16 lower-case hex digits>".
std::string xxh64_checksum_text(uint64_t h);

struct Choreography {
  std::string source;        // the audio file's name, without its folder
  std::string song;          // its stem: the output is <song>.json
  ArtifactRef model, library;
  std::vector<std::string> warnings;  // what was wrong with the input but did not stop the run
  int sample_rate = 0;       // Hz of the analysis (the model's front end)
  double duration = 0;       // s
  double tempo = 0;          // beats per minute
  std::vector<double> beats; // every music beat of the song
  std::string beat_tracker;  // "m2d" (with the three below) or "" (librosa's: the fields are not written)
  int meter = 0;             // beats per bar (2, 3, 4; 6/8 counts 2)
  double meter_confidence = 0;  // [0, 1]
  // The level choice's probability of the tempo and the best other reading (BPM), where the beat
  // network chose the level (audio/beat_tracker.h, tempo_level_confidence); empty otherwise.
  std::optional<double> tempo_confidence, tempo_alternative;
  std::vector<double> downbeats;  // s
  std::string decoding = "viterbi";
  float lambda = 1;
  bool forbid_repeats = false;
  std::vector<ChoreographyPhrase> phrases;
};

// Serialises with a fixed key order, 6 significant decimals for times.
std::string choreography_to_json(const Choreography& c);
// Parses and validates (required fields, phrase times ordered, alternatives well-formed).
// Reads version 2 and version 1 (whose "model" and "library" were paths: their base names become
// `file`, the checksums stay empty). `name` is used in messages. Throws Error(bad_file).
Choreography choreography_from_json(const std::string& text, const std::string& name);
Choreography read_choreography(const std::string& path);

}  // namespace m2d
