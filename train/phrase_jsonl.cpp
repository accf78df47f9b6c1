#include "train/phrase_jsonl.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"

namespace m2d {
namespace train {

std::vector<PhraseRecord> read_phrase_jsonl(const std::string& path, bool labelled,
                                            const std::vector<std::string>& dance_ids, int classes) {
  const std::string text = read_file(path);
  std::vector<PhraseRecord> out;
  std::istringstream in(text);
  std::string line;
  int64_t line_no = 0;
  size_t width = 0;
  std::map<std::string, int32_t> id_index;
  for (size_t i = 0; i < dance_ids.size(); ++i) id_index[dance_ids[i]] = static_cast<int32_t>(i);
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    auto fail = [&](const std::string& what) { throw Error(Status::bad_file, where + ": " + what); };
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for a number like 1e999
      fail(std::string("not JSON (") + e.what() + ")");
    }
    if (!j.is_object()) fail("a line must be a JSON object");
    PhraseRecord r;
    if (!j.contains("song") || !j["song"].is_string()) fail("\"song\" (string) is missing");
    r.song = j["song"].get<std::string>();
    if (!j.contains("index") || !j["index"].is_number_integer()) fail("\"index\" (integer) is missing");
    r.index = j["index"].get<int64_t>();
    if (j.contains("start")) {
      if (!j["start"].is_number()) fail("\"start\" must be a number (seconds)");
      r.start = j["start"].get<double>();
    }
    if (j.contains("end")) {
      if (!j["end"].is_number()) fail("\"end\" must be a number (seconds)");
      r.end = j["end"].get<double>();
    }
    if (!j.contains("u") || !j["u"].is_array() || j["u"].empty()) fail("\"u\" (array of numbers) is missing");
    r.u.reserve(j["u"].size());
    for (const auto& v : j["u"]) {
      if (!v.is_number()) fail("\"u\" holds a non-number");
      const double x = v.get<double>();
      // Checked against float's range: 1e39 is a finite double but no float32 (and converting it is UB).
      if (!(std::fabs(x) <= std::numeric_limits<float>::max())) fail("\"u\" holds a value that is not a finite float32: " + v.dump());
      r.u.push_back(static_cast<float>(x));
    }
    if (width == 0) width = r.u.size();
    if (r.u.size() != width)
      fail("\"u\" has " + std::to_string(r.u.size()) + " values, earlier lines have " + std::to_string(width));
    if (labelled) {
      if (j.contains("label")) {
        if (!j["label"].is_number_integer()) fail("\"label\" must be an integer class index");
        r.label = j["label"].get<int32_t>();
        r.dance_id = std::to_string(r.label);
      } else if (j.contains("dance_id")) {
        const auto& d = j["dance_id"];
        if (d.is_number_integer()) {
          r.label = d.get<int32_t>();
          r.dance_id = std::to_string(r.label);
        } else if (d.is_string()) {
          r.dance_id = d.get<std::string>();
          auto it = id_index.find(r.dance_id);
          if (it != id_index.end()) r.label = it->second;
          else if (!dance_ids.empty()) fail("dance_id '" + r.dance_id + "' is not among the model's m2d.model.dance_ids");
          else {
            char* endp = nullptr;
            const long v = std::strtol(r.dance_id.c_str(), &endp, 10);
            if (r.dance_id.empty() || *endp) fail("dance_id '" + r.dance_id + "' is not a class index and the model has no dance_ids");
            r.label = static_cast<int32_t>(v);
          }
        } else {
          fail("\"dance_id\" must be a string or an integer");
        }
      } else {
        fail("a labelled phrase needs \"dance_id\" or \"label\"");
      }
      if (r.label < 0 || r.label >= classes)
        fail("class " + std::to_string(r.label) + " is outside [0, " + std::to_string(classes) + ")");
      if (j.contains("style")) {
        if (!j["style"].is_string()) fail("\"style\" must be a string");
        r.style = j["style"].get<std::string>();
      }
    }
    out.push_back(std::move(r));
  }
  if (out.empty()) throw Error(Status::bad_file, path + ": no phrases (empty file)");
  return out;
}

std::string phrase_jsonl_line(const PhraseRecord& r, bool labelled) {
  nlohmann::json j;
  j["song"] = r.song;
  j["index"] = r.index;
  j["start"] = r.start;
  j["end"] = r.end;
  if (labelled) {
    j["dance_id"] = r.dance_id;
    if (!r.style.empty()) j["style"] = r.style;
  }
  // u by hand: %.9g round-trips fp32 and keeps the lines short.
  std::string head = j.dump();
  head.pop_back();
  std::string u = ",\"u\":[";
  char buf[32];
  for (size_t i = 0; i < r.u.size(); ++i) {
    std::snprintf(buf, sizeof buf, i ? ",%.9g" : "%.9g", static_cast<double>(r.u[i]));
    u += buf;
  }
  return head + u + "]}";
}

PhraseSequences to_sequences(const std::vector<PhraseRecord>& records, const std::string& what) {
  PhraseSequences ps;
  if (records.empty()) return ps;
  ps.dim = static_cast<int>(records.front().u.size());
  std::vector<std::string> order;
  std::map<std::string, std::vector<const PhraseRecord*>> by_song;
  for (const PhraseRecord& r : records) {
    auto& v = by_song[r.song];
    if (v.empty()) order.push_back(r.song);
    v.push_back(&r);
  }
  ps.song_begin = {0};
  for (const std::string& song : order) {
    auto& v = by_song[song];
    std::stable_sort(v.begin(), v.end(), [](const PhraseRecord* a, const PhraseRecord* b) { return a->index < b->index; });
    for (size_t i = 1; i < v.size(); ++i)
      if (v[i]->index == v[i - 1]->index)
        throw Error(Status::bad_file, what + ": song '" + song + "' has two phrases with index " + std::to_string(v[i]->index));
    for (const PhraseRecord* r : v) {
      ps.u.insert(ps.u.end(), r->u.begin(), r->u.end());
      ps.labels.push_back(r->label);
    }
    ps.song_begin.push_back(static_cast<int64_t>(ps.labels.size()));
  }
  return ps;
}

std::vector<int32_t> class_styles(const std::vector<PhraseRecord>& records, int classes,
                                  std::vector<std::string>* style_names) {
  std::vector<int32_t> style(classes, -1);
  std::map<std::string, int32_t> index;
  std::vector<std::string> names;
  for (const PhraseRecord& r : records) {
    if (r.style.empty() || r.label < 0) continue;
    auto it = index.find(r.style);
    if (it == index.end()) {
      it = index.emplace(r.style, static_cast<int32_t>(names.size())).first;
      names.push_back(r.style);
    }
    int32_t& s = style[r.label];
    if (s >= 0 && s != it->second)
      throw Error(Status::bad_file, "labelled phrases: dance '" + r.dance_id + "' has two styles, '" + names[s] +
                                        "' and '" + r.style + "'");
    s = it->second;
  }
  if (style_names) *style_names = names;
  return style;
}

}  // namespace train
}  // namespace m2d
