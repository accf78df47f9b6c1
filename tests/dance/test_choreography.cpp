#include <doctest/doctest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/choreography.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

Choreography sample() {
  Choreography c;
  c.source = "songs/a b.flac";
  c.song = "a b";
  c.model = {"demo", "demo.m2dw", "xxh64:00112233445566ff"};
  c.library = {"demo library", "demo_library", "xxh64:0000000000000abc"};
  c.warnings = {"a b.flac: truncated"};
  c.sample_rate = 22050;
  c.duration = 10.5;
  c.tempo = 120.2;
  for (int i = 0; i < 16; ++i) c.beats.push_back(0.5 + 0.5 * i);
  for (int p = 0; p < 2; ++p) {
    ChoreographyPhrase q;
    q.beats.assign(c.beats.begin() + 8 * p, c.beats.begin() + 8 * p + 8);
    q.start = q.beats.front();
    q.end = p == 0 ? c.beats[8] : c.beats.back() + 0.5;
    q.dance_index = p;
    q.dance_id = "d" + std::to_string(p);
    q.dance_name = "dance \"" + std::to_string(p) + "\"";
    q.dance_beats = 8;
    q.probability = 0.6f;
    q.alternatives = {{q.dance_id, q.dance_name, 0.6f}, {"d9", "other", 0.3f}};
    c.phrases.push_back(q);
  }
  return c;
}

// The sample with bars from the m2d tracker: 4/4 with a one-beat pickup.
Choreography sample_in_bars() {
  Choreography c = sample();
  c.beat_tracker = "m2d";
  c.meter = 4;
  c.meter_confidence = 0.42;
  c.tempo_confidence = 0.81;
  c.tempo_alternative = 60.1;
  for (size_t i = 1; i < c.beats.size(); i += 4) c.downbeats.push_back(c.beats[i]);
  for (size_t p = 0; p < c.phrases.size(); ++p)
    for (size_t k = 0; k < c.phrases[p].beats.size(); ++k) {
      c.phrases[p].beat_positions.push_back(static_cast<int>((8 * p + k + 3) % 4) + 1);
      c.phrases[p].bars += c.phrases[p].beat_positions.back() == 1;
    }
  return c;
}

}  // namespace

TEST_CASE("choreography: bars round trip; without a beat tracker name none of their fields is written") {
  const Choreography c = sample_in_bars();
  const std::string text = choreography_to_json(c);
  const Choreography d = choreography_from_json(text, "x.json");
  CHECK(d.beat_tracker == "m2d");
  CHECK(d.meter == 4);
  CHECK(d.meter_confidence == doctest::Approx(0.42));
  REQUIRE(d.tempo_confidence.has_value());
  CHECK(*d.tempo_confidence == doctest::Approx(0.81));
  REQUIRE(d.tempo_alternative.has_value());
  CHECK(*d.tempo_alternative == doctest::Approx(60.1));
  CHECK(d.downbeats.size() == 4);
  REQUIRE(d.phrases.size() == 2);
  CHECK(d.phrases[0].beat_positions == std::vector<int>{4, 1, 2, 3, 4, 1, 2, 3});
  CHECK(d.phrases[0].bars == 2);
  CHECK(choreography_to_json(d) == text);
  const std::string plain = choreography_to_json(sample());
  for (const char* key : {"beat_tracker", "meter", "tempo_confidence", "tempo_alternative", "downbeats", "beat_positions", "\"bars\""})
    CHECK(plain.find(key) == std::string::npos);
  // The level choice's fields are null where the tracker followed the onset envelope.
  Choreography envelope = sample_in_bars();
  envelope.tempo_confidence.reset();
  envelope.tempo_alternative.reset();
  const std::string envelope_text = choreography_to_json(envelope);
  CHECK(envelope_text.find("\"tempo_confidence\": null") != std::string::npos);
  const Choreography e = choreography_from_json(envelope_text, "x.json");
  CHECK(!e.tempo_confidence.has_value());
  CHECK(choreography_to_json(e) == envelope_text);
  std::string broken = text;
  broken.replace(broken.find("[\n    4,"), 8, "[\n    9,");
  CHECK_THROWS_WITH(choreography_from_json(broken, "x.json"), doctest::Contains("bar positions 1..meter"));
}

TEST_CASE("choreography: JSON round trip") {
  const Choreography c = sample();
  const std::string text = choreography_to_json(c);
  const Choreography d = choreography_from_json(text, "x.json");
  CHECK(d.song == c.song);
  CHECK(d.model.file == "demo.m2dw");
  CHECK(d.model.checksum == "xxh64:00112233445566ff");
  CHECK(d.library.id == "demo library");
  CHECK(d.warnings == c.warnings);
  CHECK(d.tempo == doctest::Approx(120.2));
  CHECK(d.beats.size() == 16);
  REQUIRE(d.phrases.size() == 2);
  CHECK(d.phrases[1].dance_name == "dance \"1\"");
  CHECK(d.phrases[1].alternatives[1].probability == doctest::Approx(0.3));
  CHECK(d.phrases[0].end == doctest::Approx(4.5));
  CHECK(choreography_to_json(d) == text);
}

TEST_CASE("choreography: version 1 files (model and library as paths) are still read, by base name") {
  std::string text = choreography_to_json(sample());
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
  j["version"] = 1;
  j["model_id"] = "old";
  j["model"] = "/home/someone/models/old.m2dw";
  j["library"] = "/home/someone/models/old_library/";
  j.erase("warnings");
  const Choreography d = choreography_from_json(j.dump(), "v1.json");
  CHECK(d.model.id == "old");
  CHECK(d.model.file == "old.m2dw");
  CHECK(d.library.file == "old_library");
  CHECK(d.model.checksum.empty());
  j["version"] = 3;
  CHECK_THROWS_WITH(choreography_from_json(j.dump(), "v3.json"), doctest::Contains("v3.json: choreography version 3"));
  j["version"] = 2;
  CHECK_THROWS_WITH(choreography_from_json(j.dump(), "v2.json"), doctest::Contains("field 'model' must be an object"));
}

TEST_CASE("choreography: malformed files are errors") {
  std::string text = choreography_to_json(sample());
  CHECK_THROWS_WITH(choreography_from_json("{", "x.json"), doctest::Contains("x.json: not valid JSON"));
  CHECK_THROWS_WITH(choreography_from_json("{\"format\":\"other\"}", "x.json"), doctest::Contains("not an m2d choreography"));
  std::string broken = text;
  broken.replace(broken.find("\"dance_id\""), 10, "\"dance_xx\"");
  CHECK_THROWS_WITH(choreography_from_json(broken, "x.json"), doctest::Contains("phrases[0]: missing field 'dance_id'"));
}

TEST_CASE("choreography: output is valid against docs/choreography.schema.json") {
  const std::string dir = m2d_test::temp_dir("schema");
  write_file_atomic(dir + "/good.json", choreography_to_json(sample()));
  write_file_atomic(dir + "/bars.json", choreography_to_json(sample_in_bars()));
  CHECK(std::system((std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/dance/validate_choreography.py " + dir +
                     "/bars.json").c_str()) == 0);
  Choreography bad = sample();
  bad.phrases[1].probability = 1.5f;
  write_file_atomic(dir + "/bad.json", choreography_to_json(bad));
  const std::string tool = std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/dance/validate_choreography.py ";
  CHECK(std::system((tool + dir + "/good.json").c_str()) == 0);
  CHECK(std::system((tool + dir + "/bad.json 2>/dev/null").c_str()) != 0);
}
