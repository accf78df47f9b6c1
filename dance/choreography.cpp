#include "dance/choreography.h"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/version.h"

namespace m2d {
namespace {

using ojson = nlohmann::ordered_json;
constexpr const char* kFormat = "m2d-choreography";
constexpr int kVersion = formats::choreography;  // common/version.h

// Microsecond resolution is far below a video frame; rounding keeps files diff-friendly.
double round_time(double t) { return std::round(t * 1e6) / 1e6; }
double round_prob(double p) { return std::round(p * 1e7) / 1e7; }

[[noreturn]] void bad(const std::string& name, const std::string& what) { throw Error(Status::bad_file, name + ": " + what); }

const ojson& need(const ojson& o, const char* key, const std::string& where) {
  if (!o.is_object() || !o.contains(key)) bad(where, std::string("missing field '") + key + "'");
  return o[key];
}
double num(const ojson& o, const char* key, const std::string& where) {
  const ojson& v = need(o, key, where);
  if (!v.is_number()) bad(where, std::string("field '") + key + "' must be a number");
  return v.get<double>();
}
std::string str(const ojson& o, const char* key, const std::string& where) {
  const ojson& v = need(o, key, where);
  if (!v.is_string()) bad(where, std::string("field '") + key + "' must be a string");
  return v.get<std::string>();
}
std::vector<double> times(const ojson& o, const char* key, const std::string& where) {
  const ojson& v = need(o, key, where);
  if (!v.is_array()) bad(where, std::string("field '") + key + "' must be an array of seconds");
  std::vector<double> out;
  for (const ojson& t : v) {
    if (!t.is_number()) bad(where, std::string("field '") + key + "' must hold numbers");
    out.push_back(t.get<double>());
    if (out.size() > 1 && out.back() < out[out.size() - 2]) bad(where, std::string("field '") + key + "' must be non-decreasing");
  }
  return out;
}

ojson ref_json(const ArtifactRef& r) { return {{"id", r.id}, {"file", r.file}, {"checksum", r.checksum}}; }

ArtifactRef ref_from_json(const ojson& j, const char* key, const std::string& where) {
  const ojson& v = need(j, key, where);
  if (!v.is_object()) bad(where, std::string("field '") + key + "' must be an object {id, file, checksum}");
  const std::string w = where + ": " + key;
  return {str(v, "id", w), str(v, "file", w), str(v, "checksum", w)};
}

std::string base_name(const std::string& path) {
  std::string s = path;
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  const size_t slash = s.rfind('/');
  return slash == std::string::npos ? s : s.substr(slash + 1);
}

}  // namespace

std::string xxh64_checksum_text(uint64_t h) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return std::string("xxh64:") + hex;
}

std::string choreography_to_json(const Choreography& c) {
  ojson j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["source"] = c.source;
  j["song"] = c.song;
  j["model"] = ref_json(c.model);
  j["library"] = ref_json(c.library);
  j["warnings"] = c.warnings;
  j["sample_rate"] = c.sample_rate;
  j["duration"] = round_time(c.duration);
  j["tempo"] = round_time(c.tempo);
  ojson beats = ojson::array();
  for (double b : c.beats) beats.push_back(round_time(b));
  j["beats"] = beats;
  if (!c.beat_tracker.empty()) {  // librosa's tracker: the choreography of earlier versions, byte for byte
    j["beat_tracker"] = c.beat_tracker;
    j["meter"] = c.meter;
    j["meter_confidence"] = round_prob(static_cast<float>(c.meter_confidence));
    j["tempo_confidence"] = c.tempo_confidence ? ojson(round_prob(static_cast<float>(*c.tempo_confidence))) : ojson(nullptr);
    j["tempo_alternative"] = c.tempo_alternative ? ojson(round_time(*c.tempo_alternative)) : ojson(nullptr);
    ojson downs = ojson::array();
    for (double b : c.downbeats) downs.push_back(round_time(b));
    j["downbeats"] = downs;
  }
  j["decoding"] = {{"method", c.decoding}, {"lambda", c.lambda}, {"forbid_repeats", c.forbid_repeats}};
  ojson phrases = ojson::array();
  for (const ChoreographyPhrase& p : c.phrases) {
    ojson q;
    q["start"] = round_time(p.start);
    q["end"] = round_time(p.end);
    ojson pb = ojson::array();
    for (double b : p.beats) pb.push_back(round_time(b));
    q["beats"] = pb;
    if (!c.beat_tracker.empty()) {
      q["bars"] = p.bars;
      q["beat_positions"] = p.beat_positions;
    }
    q["dance_index"] = p.dance_index;
    q["dance_id"] = p.dance_id;
    q["dance_name"] = p.dance_name;
    q["dance_beats"] = p.dance_beats;
    q["probability"] = round_prob(p.probability);
    ojson alts = ojson::array();
    for (const ChoreographyAlternative& a : p.alternatives)
      alts.push_back({{"dance_id", a.dance_id}, {"dance_name", a.dance_name}, {"probability", round_prob(a.probability)}});
    q["alternatives"] = alts;
    phrases.push_back(q);
  }
  j["phrases"] = phrases;
  return j.dump(1) + "\n";
}

Choreography choreography_from_json(const std::string& text, const std::string& name) {
  ojson j;
  try {
    j = ojson::parse(text);
  } catch (const ojson::exception& e) {
    bad(name, std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("format") || j["format"] != kFormat) bad(name, "not an m2d choreography (field 'format')");
  const double version = num(j, "version", name);
  if (version != kVersion && version != 1)
    bad(name, "choreography version " + j["version"].dump() + " is not one this build reads (1, " + std::to_string(kVersion) + ")");
  Choreography c;
  c.source = str(j, "source", name);
  c.song = str(j, "song", name);
  if (version == 1) {  // "model_id", "model" (a path, optional), "library" (a folder path)
    c.model.id = str(j, "model_id", name);
    if (j.contains("model") && j["model"].is_string()) c.model.file = base_name(j["model"].get<std::string>());
    c.library.file = base_name(str(j, "library", name));
    c.library.id = c.library.file;
  } else {
    c.model = ref_from_json(j, "model", name);
    c.library = ref_from_json(j, "library", name);
    if (j.contains("warnings")) {
      const ojson& w = j["warnings"];
      if (!w.is_array()) bad(name, "field 'warnings' must be an array of strings");
      for (const ojson& s : w) {
        if (!s.is_string()) bad(name, "field 'warnings' must be an array of strings");
        c.warnings.push_back(s.get<std::string>());
      }
    }
  }
  c.sample_rate = static_cast<int>(num(j, "sample_rate", name));
  c.duration = num(j, "duration", name);
  c.tempo = num(j, "tempo", name);
  c.beats = times(j, "beats", name);
  if (j.contains("beat_tracker") && j["beat_tracker"].is_string()) {
    c.beat_tracker = j["beat_tracker"].get<std::string>();
    c.meter = static_cast<int>(num(j, "meter", name));
    if (c.meter < 1 && c.meter != 0) bad(name, "field 'meter' must be >= 0");
    if (j.contains("meter_confidence") && j["meter_confidence"].is_number()) c.meter_confidence = j["meter_confidence"].get<double>();
    if (j.contains("tempo_confidence") && j["tempo_confidence"].is_number()) c.tempo_confidence = j["tempo_confidence"].get<double>();
    if (j.contains("tempo_alternative") && j["tempo_alternative"].is_number()) c.tempo_alternative = j["tempo_alternative"].get<double>();
    if (j.contains("downbeats")) c.downbeats = times(j, "downbeats", name);
  }
  if (j.contains("decoding") && j["decoding"].is_object()) {
    const ojson& d = j["decoding"];
    if (d.contains("method") && d["method"].is_string()) c.decoding = d["method"].get<std::string>();
    if (d.contains("lambda") && d["lambda"].is_number()) c.lambda = d["lambda"].get<float>();
    if (d.contains("forbid_repeats") && d["forbid_repeats"].is_boolean()) c.forbid_repeats = d["forbid_repeats"].get<bool>();
  }
  const ojson& phrases = need(j, "phrases", name);
  if (!phrases.is_array()) bad(name, "field 'phrases' must be an array");
  for (size_t i = 0; i < phrases.size(); ++i) {
    const std::string where = name + ": phrases[" + std::to_string(i) + "]";
    const ojson& q = phrases[i];
    ChoreographyPhrase p;
    p.start = num(q, "start", where);
    p.end = num(q, "end", where);
    if (!(p.end > p.start)) bad(where, "end must be after start");
    if (!c.phrases.empty() && p.start < c.phrases.back().end - 1e-6) bad(where, "starts before the previous phrase ends");
    p.beats = times(q, "beats", where);
    if (p.beats.empty()) bad(where, "a phrase needs at least one beat");
    if (q.contains("beat_positions")) {
      const ojson& bp = q["beat_positions"];
      if (!bp.is_array() || bp.size() != p.beats.size()) bad(where, "field 'beat_positions' must hold one number per beat");
      for (const ojson& v : bp) {
        if (!v.is_number_integer() || v.get<int>() < 1 || (c.meter > 0 && v.get<int>() > c.meter))
          bad(where, "field 'beat_positions' must hold bar positions 1..meter");
        p.beat_positions.push_back(v.get<int>());
      }
      if (q.contains("bars")) p.bars = static_cast<int>(num(q, "bars", where));
    }
    p.dance_index = static_cast<int>(num(q, "dance_index", where));
    p.dance_id = str(q, "dance_id", where);
    p.dance_name = str(q, "dance_name", where);
    p.dance_beats = static_cast<int>(num(q, "dance_beats", where));
    p.probability = static_cast<float>(num(q, "probability", where));
    const ojson& alts = need(q, "alternatives", where);
    if (!alts.is_array()) bad(where, "field 'alternatives' must be an array");
    for (const ojson& a : alts)
      p.alternatives.push_back({str(a, "dance_id", where), str(a, "dance_name", where),
                                static_cast<float>(num(a, "probability", where))});
    c.phrases.push_back(std::move(p));
  }
  return c;
}

Choreography read_choreography(const std::string& path) { return choreography_from_json(read_file(path), path); }

}  // namespace m2d
