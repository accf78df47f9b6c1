// Results do not depend on how the job is threaded: m2d-infer's choreography JSON is byte for
// byte the same at --threads 1 and 2, songs one after another or side by side
// (--songs-at-once), and m2d-analyze's JSON (its timings aside) the same at 1 and 2 threads.
// Generated songs (bench/make_song.py, two tempi) and a random small model (tools/convert.py).
#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/wait.h>

#include "dance/library.h"
#include "test_helpers.h"

namespace {

using m2d_test::bin;
using m2d_test::Ran;
using m2d_test::run;

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Two songs of different lengths and tempi; shorter under the sanitizers.
struct Songs {
  std::string dir, model, lib, a, b;
};

Songs make_songs(const std::string& name) {
  Songs s;
  s.dir = m2d_test::temp_dir(name);
  s.model = s.dir + "/model.m2dw";
  s.lib = std::string(M2D_SOURCE_DIR) + "/models/demo_library";
  const int k = m2d::DanceLibrary::load(s.lib).size();
  const Ran conv = run(std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/tools/convert.py --random 5 --config small --k " +
                       std::to_string(k) + " --transition --model-id test-threads " + s.model);
  REQUIRE_MESSAGE(conv.rc == 0, conv.out);
  const bool sanitized = std::getenv("M2D_SANITIZED") != nullptr;
  s.a = s.dir + "/song_a.wav";
  s.b = s.dir + "/song_b.wav";
  const std::string make = std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR + "/bench/make_song.py ";
  for (const auto& [path, args] : {std::make_pair(s.a, sanitized ? " 16 128 1" : " 24 128 1"),
                                   std::make_pair(s.b, sanitized ? " 15 97 2" : " 17 97 2")}) {
    const Ran m = run(make + path + args);
    REQUIRE_MESSAGE(m.rc == 0, m.out);
  }
  return s;
}

}  // namespace

TEST_CASE("m2d-infer: the same choreography bytes at 1 and 2 threads, one song at a time or side by side") {
  const Songs s = make_songs("threads");
  const std::string base = bin("m2d-infer") + " --model " + s.model + " --library " + s.lib + " --top-k 3 ";
  const std::pair<const char*, const char*> runs[] = {
      {"t1", "--threads 1"}, {"t2", "--threads 2 --songs-at-once 1"}, {"t2x2", "--threads 2 --songs-at-once 2"},
      {"t2auto", "--threads 2 --profile"}};
  for (const auto& [out, opts] : runs) {
    const Ran r = run(base + opts + " --out-dir " + s.dir + "/" + out + " " + s.a + " " + s.b);
    CAPTURE(r.out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("2 written, 0 failed") != std::string::npos);
    // The progress lines keep the list order whatever order the songs finish in.
    CHECK(r.out.find("0/2 song_a") < r.out.find("1/2 song_b"));
  }
  // The profile names every stage of the job.
  const Ran p = run(base + "--threads 2 --profile --out-dir " + s.dir + "/p " + s.a);
  for (const char* stage : {"model load", "decode", "resample", "STFT/mel", "onset/beats", "melody", "structure",
                            "phrase tensors", "graph", "decoding", "outputs"}) {
    CAPTURE(stage);
    CHECK(p.out.find(stage) != std::string::npos);
  }
  for (const char* song : {"song_a", "song_b"}) {
    CAPTURE(song);
    const std::string want = slurp(s.dir + "/t1/" + song + ".json");
    REQUIRE(want.size() > 100);
    CHECK(nlohmann::json::parse(want)["phrases"].size() >= 2);
    for (const char* out : {"t2", "t2x2", "t2auto"}) {
      CAPTURE(out);
      CHECK(slurp(s.dir + "/" + out + "/" + song + ".json") == want);
    }
  }
}

TEST_CASE("m2d-analyze: the same analysis at 1 and 2 threads (timings aside)") {
  const Songs s = make_songs("analyze_threads");
  nlohmann::json j[2];
  for (int t = 1; t <= 2; ++t) {
    const std::string out = s.dir + "/a" + std::to_string(t) + ".json";
    const Ran r = run(bin("m2d-analyze") + " " + s.a + " --json " + out + " --threads " + std::to_string(t) +
                      " --phrase-tensors " + s.dir + "/x" + std::to_string(t) + ".npy");
    CAPTURE(r.out);
    REQUIRE(r.rc == 0);
    j[t - 1] = nlohmann::json::parse(slurp(out));
    j[t - 1].erase("seconds");
    j[t - 1].erase("cpu_seconds");
  }
  CHECK(j[0].dump() == j[1].dump());
  CHECK(slurp(s.dir + "/x1.npy") == slurp(s.dir + "/x2.npy"));
}
