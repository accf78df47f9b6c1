// End to end: m2d-infer's audio mode on corpus songs with a broken file in the middle of the
// batch, the outputs checked against the schema, then m2d-eval on what it wrote.
#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "common/atomic_file.h"
#include "test_helpers.h"

namespace {

using m2d_test::Ran;
using m2d_test::run;

std::string bin(const char* tool) { return std::string(M2D_BIN_DIR) + "/" + tool; }

}  // namespace

TEST_CASE("m2d-infer: a batch with a broken file in the middle writes the rest, valid, with pictures") {
  const std::string dir = m2d_test::temp_dir("infer");
  const std::string model = dir + "/model.m2dw";
  const std::string lib = std::string(M2D_SOURCE_DIR) + "/models/demo_library";
  const int k = m2d::DanceLibrary::load(lib).size();
  const Ran conv = run(std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/convert.py --random 3 --config small --k " +
                       std::to_string(k) + " --transition --model-id test-random " + model);
  REQUIRE_MESSAGE(conv.rc == 0, conv.out);
  m2d::write_file_atomic(dir + "/broken.wav", std::string("RIFF\x10\0\0\0WAVEjunkjunkjunk", 24));
  const std::string corpus = std::string(M2D_SHARED_DIR) + "/corpus/";
  const std::string songs = corpus + "edge_hires_96k.flac " + dir + "/broken.wav " + corpus + "midi_say_what.flac";
  const Ran r = run(bin("m2d-infer") + " --model " + model + " --library " + lib + " --out-dir " + dir + "/out --threads 2" +
                    " --plot " + dir + "/out/{song}.svg --html " + dir + "/out/{song}.html --motion --top-k 3 " + songs);
  CAPTURE(r.out);
  CHECK(r.rc == 1);  // some failed
  CHECK(r.out.find("m2d-infer: " + dir + "/broken.wav") != std::string::npos);
  CHECK(r.out.find("2 written, 1 failed") != std::string::npos);
  for (const char* song : {"edge_hires_96k", "midi_say_what"}) {
    CAPTURE(song);
    const std::string base = dir + "/out/" + song;
    for (const char* ext : {".json", ".svg", ".html", ".bvh", ".joints.npy", ".2d.npy"})
      CHECK(std::filesystem::exists(base + ext));
    const Ran v = run(std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/dance/validate_choreography.py " + base + ".json");
    CHECK_MESSAGE(v.rc == 0, v.out);
    const auto j = nlohmann::json::parse(m2d::read_file(base + ".json"));
    CHECK(j["model_id"] == "test-random");
    CHECK(!j["phrases"].empty());
    CHECK(j["phrases"][0]["alternatives"].size() == 3);
  }
  CHECK(!std::filesystem::exists(dir + "/out/broken.json"));

  // m2d-eval on the choreography: the metrics and both baselines.
  const Ran e = run(bin("m2d-eval") + " --choreography " + dir + "/out/midi_say_what.json --random-trials 2");
  REQUIRE_MESSAGE(e.rc == 0, e.out);
  const auto m = nlohmann::json::parse(e.out);
  for (const char* key : {"beat_coverage", "beat_hit_rate", "beat_align_score"}) {
    CHECK(m[key].is_number());
    CHECK(m["baselines"]["random"][key].is_number());
    CHECK(m["baselines"]["no_warp"][key].is_number());
  }
  CHECK(m["music_beats"].get<int>() > 20);
  // And on the motion file it wrote, against the beats in the choreography.
  const Ran e2 = run(bin("m2d-eval") + " --motion " + dir + "/out/midi_say_what.joints.npy --fps 30 --beats " + dir +
                     "/out/midi_say_what.json");
  REQUIRE_MESSAGE(e2.rc == 0, e2.out);
  CHECK(nlohmann::json::parse(e2.out)["beat_hit_rate"].get<double>() >= 0);

  // Bad input: a library whose size is not the model's K is refused before any song runs.
  const std::string small = m2d_test::write_library("infer_k", {{"a"}, {"b"}});
  const Ran bad = run(bin("m2d-infer") + " --model " + model + " --library " + small + " --out-dir " + dir + "/o2 " + songs);
  CHECK(bad.rc == 2);
  CHECK(bad.out.find("K = " + std::to_string(k) + " dance phrases but library") != std::string::npos);
  const Ran bad2 = run(bin("m2d-eval") + " --motion " + dir + "/nothing.npy --beats " + dir + "/out/midi_say_what.json");
  CHECK(bad2.rc == 4);
  CHECK(bad2.out.rfind("m2d-eval: ", 0) == 0);
}
