// Co-ascent pieces (M_0 by style, the rescaling) and m2d-coascent end to end on JSONL files.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "nets/weight_file.h"
#include "train/coascent.h"
#include "train/phrase_jsonl.h"
#include "train/rng.h"

using namespace m2d;
using namespace m2d::train;
namespace fs = std::filesystem;

TEST_CASE("M_0 counts consecutive labelled phrases by style, add-one smoothed, rows normalised") {
  // Classes 0,1 style 0; class 2 style 1; class 3 unknown style.
  PhraseSequences dl;
  dl.dim = 1;
  dl.u = {0, 0, 0, 0};
  dl.labels = {0, 2, 1, 2};   // one song: style 0 -> 1 -> 0 -> 1
  dl.song_begin = {0, 4};
  const std::vector<float> m = initial_transition(dl, {0, 0, 1, -1}, 4);
  // counts: (0->1) twice, (1->0) once. Row 0 (style 0): to classes 0,1 (style 0): 1+0; to 2 (style 1): 1+2; to 3: 1.
  CHECK(m[0 * 4 + 0] == doctest::Approx(1.0 / 6));
  CHECK(m[0 * 4 + 2] == doctest::Approx(3.0 / 6));
  CHECK(m[0 * 4 + 3] == doctest::Approx(1.0 / 6));
  // Row 2 (style 1): to 0,1: 1+1 each; to 2: 1; to 3: 1.
  CHECK(m[2 * 4 + 0] == doctest::Approx(2.0 / 6));
  CHECK(m[2 * 4 + 2] == doctest::Approx(1.0 / 6));
  // Row 3 (unknown): uniform.
  CHECK(m[3 * 4 + 1] == doctest::Approx(0.25));
}

TEST_CASE("rescaling: p_t <- p_t ⊙ (p_{t-1} M), renormalised, per song; first phrase unchanged") {
  const int k = 2;
  const std::vector<float> m = {0.9f, 0.1f, 0.2f, 0.8f};
  const std::vector<float> p = {0.8f, 0.2f, 0.5f, 0.5f, 0.5f, 0.5f};  // song A: 2 phrases, song B: 1
  const std::vector<float> r = rescale_with_transition(p, {0, 2, 3}, m, k, 1);
  CHECK(r[0] == doctest::Approx(0.8f));
  const double prior0 = 0.8 * 0.9 + 0.2 * 0.2, prior1 = 0.8 * 0.1 + 0.2 * 0.8;
  CHECK(r[2] == doctest::Approx(0.5 * prior0 / (0.5 * prior0 + 0.5 * prior1)));
  CHECK(r[4] == doctest::Approx(0.5f));  // first phrase of song B
}

TEST_CASE("phrase JSONL: round trip, and bad lines name the file, the line and the field") {
  fs::create_directories("train_jsonl");
  PhraseRecord r;
  r.song = "a.wav";
  r.index = 2;
  r.start = 1.5;
  r.end = 3.25;
  r.u = {0.1f, -2.5f, 3e-8f};
  r.dance_id = "7";
  r.style = "pop";
  write_file_atomic("train_jsonl/ok.jsonl", phrase_jsonl_line(r, true) + "\n");
  const auto back = read_phrase_jsonl("train_jsonl/ok.jsonl", true, {}, 16);
  REQUIRE(back.size() == 1);
  CHECK(back[0].u == r.u);
  CHECK(back[0].label == 7);
  CHECK(back[0].style == "pop");
  CHECK(back[0].end == 3.25);
  const std::string base = R"({"song":"a","index":0,"u":[1,2,3])";
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"{not json", "not JSON"},
      {R"({"index":0,"u":[1]})", "\"song\""},
      {base + R"(,"label":99})", "outside [0, 16)"},
      {base + "}", "needs \"dance_id\" or \"label\""},
      {base + R"(,"label":1}
{"song":"a","index":1,"u":[1,2],"label":1})", "earlier lines have 3"},
  };
  for (const auto& item : bad) {
    const std::string& text = item.first;  // not a structured binding: clang 14 can't capture one (CAPTURE)
    const std::string& expect = item.second;
    CAPTURE(text);
    write_file_atomic("train_jsonl/bad.jsonl", text + "\n");
    try {
      read_phrase_jsonl("train_jsonl/bad.jsonl", true, {}, 16);
      FAIL("no error");
    } catch (const Error& e) {
      CHECK(e.status() == Status::bad_file);
      CHECK(std::string(e.what()).find("train_jsonl/bad.jsonl:") != std::string::npos);
      CHECK(std::string(e.what()).find(expect) != std::string::npos);
    }
  }
}

TEST_CASE("m2d-coascent end to end: JSONL in, a weight file out, progress per round; bad input exits 3") {
  const fs::path dir = "train_cli";
  fs::create_directories(dir);
  // A model from the weight-file test helper is not reachable here; build one of the small
  // configuration with the writer, every tensor random.
  ModelConfig config = small_model_config(8);
  {
    WeightWriter w(config);
    Rng rng(1);
    for (const TensorSpec& t : expected_tensors(config)) {
      int64_t n = 1;
      for (int64_t d : t.shape) n *= d;
      std::vector<float> v(static_cast<size_t>(n));
      const bool var = t.name.find("running_var") != std::string::npos;
      for (float& x : v) x = static_cast<float>(var ? 1.0 : 0.1 * rng.normal());
      w.add(t.name, t.shape, v.data());
    }
    w.write((dir / "in.m2dw").string());
  }
  // Two labelled songs and six unlabelled ones; class c's embedding is a prototype plus noise.
  Rng rng(2);
  const int e = config.arch.embed_dim;
  std::vector<std::vector<float>> proto(8, std::vector<float>(e));
  for (auto& p : proto)
    for (float& x : p) x = static_cast<float>(rng.normal());
  std::string lab, unl;
  for (int s = 0; s < 8; ++s)
    for (int t = 0; t < 10; ++t) {
      PhraseRecord r;
      r.song = "song" + std::to_string(s);
      r.index = t;
      r.start = 2.0 * t;
      r.end = 2.0 * t + 2;
      const int c = (s + t) % 8;
      r.u = proto[c];
      for (float& x : r.u) x += static_cast<float>(0.3 * rng.normal());
      r.dance_id = std::to_string(c);
      r.style = c < 4 ? "a" : "b";
      (s < 2 ? lab : unl) += phrase_jsonl_line(r, s < 2) + "\n";
    }
  write_file_atomic((dir / "l.jsonl").string(), lab);
  write_file_atomic((dir / "u.jsonl").string(), unl);
  const std::string exe = std::string(M2D_BIN_DIR) + "/m2d-coascent";
  const std::string args = " --model " + (dir / "in.m2dw").string() + " --labelled " + (dir / "l.jsonl").string() +
                           " --unlabelled " + (dir / "u.jsonl").string() + " --out " + (dir / "out.m2dw").string() +
                           " --rounds 2 --epochs 3 --batch 8 --val 0.2 --threads 1";
  fs::remove(dir / "out.m2dw");
  const int rc = std::system((exe + args + " > " + (dir / "log.txt").string() + " 2>&1").c_str());
  CHECK(rc == 0);
  const std::string log = read_file((dir / "log.txt").string());
  CAPTURE(log);
  CHECK(log.find("round 0: kept") != std::string::npos);
  CHECK(log.find("validation accuracy") != std::string::npos);
  auto out = WeightFile::open((dir / "out.m2dw").string());
  CHECK(out->has_transition());
  CHECK(out->read_f32("encoder.conv1.weight") == WeightFile::open((dir / "in.m2dw").string())->read_f32("encoder.conv1.weight"));
  // A malformed unlabelled file: exit code 3 (bad file), the message names file and line.
  write_file_atomic((dir / "bad.jsonl").string(), unl.substr(0, unl.find('\n') + 1) + "{\"song\": 1}\n");
  const std::string bad_args = " --model " + (dir / "in.m2dw").string() + " --labelled " + (dir / "l.jsonl").string() +
                               " --unlabelled " + (dir / "bad.jsonl").string() + " --out " + (dir / "out2.m2dw").string();
  const int rc2 = std::system((exe + bad_args + " > " + (dir / "log2.txt").string() + " 2>&1").c_str());
  CHECK(WEXITSTATUS(rc2) == 3);
  const std::string log2 = read_file((dir / "log2.txt").string());
  CHECK(log2.find("m2d-coascent: ") == 0);
  CHECK(log2.find("bad.jsonl:2") != std::string::npos);
  CHECK(!fs::exists(dir / "out2.m2dw"));
}
