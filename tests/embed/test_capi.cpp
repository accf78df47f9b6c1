// The C API end to end: errors as statuses with messages, and several contexts on one model on
// several threads giving byte-identical choreographies (also built with -fsanitize=thread,
// tests/embed/tsan.sh, at threads = 1 per context: libgomp is not TSan-instrumented).
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "common/atomic_file.h"
#include "m2d.h"
#include "m2d.hpp"
#include "tests/temp_dir.h"

namespace {

std::string lib_dir() { return std::string(M2D_SOURCE_DIR) + "/models/demo_library"; }

// A random small model with the demo library's K (tools/convert.py), made once per process.
const std::string& model_path() {
  static const std::string path = [] {
    const std::string dir = m2d_test::scratch_dir("m2d-embed-", "capi");
    const std::string p = dir + "/model.m2dw";
    const std::string cmd = std::string(M2D_PYTHON) + " " + M2D_SOURCE_DIR +
                            "/tools/convert.py --random 3 --config small --k 107 --transition --model-id embed " + p +
                            " > /dev/null";
    REQUIRE(std::system(cmd.c_str()) == 0);
    return p;
  }();
  return path;
}

std::string song() { return std::string(M2D_TEST_DATA) + "/corpus/edge_hires_96k.flac"; }

}  // namespace

TEST_CASE("C API: bad input is a status and a message naming it") {
  m2d_error err;
  m2d_model* m = nullptr;
  CHECK(m2d_model_open("/nonexistent/model.m2dw", lib_dir().c_str(), &m, &err) != M2D_STATUS_OK);
  CHECK(m == nullptr);
  CHECK(std::string(err.message).find("/nonexistent/model.m2dw") != std::string::npos);
  CHECK(m2d_model_open(nullptr, nullptr, &m, &err) == M2D_STATUS_BAD_ARGUMENT);

  REQUIRE(m2d_model_open(model_path().c_str(), lib_dir().c_str(), &m, &err) == M2D_STATUS_OK);
  CHECK(m2d_model_num_classes(m) == 107);
  const std::string identity = m2d_model_identity_json(m);  // names, no paths
  CHECK(identity.find("\"model\":{\"checksum\":\"xxh64:") != std::string::npos);
  CHECK(identity.find("\"file\":\"model.m2dw\",\"id\":\"embed\"") != std::string::npos);
  CHECK(identity.find("\"library\":{\"checksum\":\"xxh64:") != std::string::npos);
  CHECK(identity.find('/') == std::string::npos);
  m2d_context_options o;
  m2d_context_options_default(&o);
  o.max_batch = 0;
  m2d_context* c = nullptr;
  CHECK(m2d_context_create(m, &o, &c, &err) == M2D_STATUS_BAD_ARGUMENT);
  CHECK(std::string(err.message).find("max_batch") != std::string::npos);
  m2d_context_options_default(&o);
  o.threads = 1;
  CHECK(m2d_context_workspace_bytes(m, &o) > 0);
  REQUIRE(m2d_context_create(m, &o, &c, &err) == M2D_STATUS_OK);
  m2d_result* r = nullptr;
  const char junk[] = "RIFF\x10\0\0\0WAVEjunkjunkjunk";
  CHECK(m2d_context_choreograph_memory(c, junk, sizeof junk, "upload.wav", &r, &err) == M2D_STATUS_BAD_FILE);
  CHECK(std::string(err.message).find("upload.wav") != std::string::npos);
  CHECK(r == nullptr);
  CHECK(m2d_context_choreograph_file(c, "/nonexistent.ogg", &r, &err) != M2D_STATUS_OK);
  m2d_context_free(c);
  m2d_model_close(m);
}

TEST_CASE("C API: a model opened for bf16 runs bf16 where the CPU has it, fp32 elsewhere") {
  m2d_error err;
  m2d_model* m = nullptr;
  CHECK(m2d_model_open_precision(model_path().c_str(), lib_dir().c_str(), m2d_precision(7), &m, &err) ==
        M2D_STATUS_BAD_ARGUMENT);
  CHECK(std::string(err.message).find("precision") != std::string::npos);
  REQUIRE(m2d_model_open_precision(model_path().c_str(), lib_dir().c_str(), M2D_PRECISION_BF16, &m, &err) == M2D_STATUS_OK);
  const m2d_precision runs = m2d_model_precision(m);
  CHECK((runs == M2D_PRECISION_BF16 || runs == M2D_PRECISION_FP32));
  MESSAGE("bf16 asked, runs " << (runs == M2D_PRECISION_BF16 ? "bf16" : "fp32"));
  m2d_context_options o;
  m2d_context_options_default(&o);
  o.threads = 1;
  m2d_context* c = nullptr;
  REQUIRE(m2d_context_create(m, &o, &c, &err) == M2D_STATUS_OK);
  m2d_context_free(c);
  m2d_model_close(m);
  REQUIRE(m2d_model_open(model_path().c_str(), lib_dir().c_str(), &m, &err) == M2D_STATUS_OK);
  CHECK(m2d_model_precision(m) == M2D_PRECISION_FP32);
  m2d_model_close(m);
  // int8 needs a quantised file (m2d-convert quantize); the demo model is not one.
  m = nullptr;
  CHECK(m2d_model_open_precision(model_path().c_str(), lib_dir().c_str(), M2D_PRECISION_INT8, &m, &err) ==
        M2D_STATUS_BAD_ARGUMENT);
  CHECK(m == nullptr);
  CHECK(std::string(err.message).find("quantise it with m2d-convert quantize") != std::string::npos);
}

TEST_CASE("C API: the beat tracker option (m2d by default: bars; librosa: the earlier choreography)") {
  m2d_error err{};
  m2d_model* m = nullptr;
  REQUIRE(m2d_model_open(model_path().c_str(), lib_dir().c_str(), &m, &err) == M2D_STATUS_OK);
  m2d_context_options o;
  m2d_context_options_default(&o);
  CHECK(o.beats == M2D_BEATS_M2D);
  o.threads = 1;
  o.beats = 7;
  m2d_context* c = nullptr;
  CHECK(m2d_context_create(m, &o, &c, &err) == M2D_STATUS_BAD_ARGUMENT);
  CHECK(std::string(err.message).find("beats") != std::string::npos);
  for (int beats : {M2D_BEATS_M2D, M2D_BEATS_LIBROSA}) {
    CAPTURE(beats);
    o.beats = beats;
    REQUIRE(m2d_context_create(m, &o, &c, &err) == M2D_STATUS_OK);
    m2d_result* r = nullptr;
    REQUIRE(m2d_context_choreograph_file(c, song().c_str(), &r, &err) == M2D_STATUS_OK);
    const std::string json = m2d_result_json(r);
    CHECK((json.find("\"beat_tracker\"") != std::string::npos) == (beats == M2D_BEATS_M2D));
    CHECK((json.find("\"beat_positions\"") != std::string::npos) == (beats == M2D_BEATS_M2D));
    m2d_result_free(r);
    m2d_context_free(c);
  }
  m2d_model_close(m);
}

TEST_CASE("C API: file and memory give the same choreography; contexts on threads agree") {
  m2d::api::Model model(model_path(), lib_dir());
  m2d_context_options o;
  m2d_context_options_default(&o);
  o.threads = 1;
  o.max_batch = 4;
  m2d::api::Context first(model, &o);
  const m2d::api::Result ref = first.choreograph_file(song());
  REQUIRE(ref.num_phrases() > 0);
  const std::string bytes = m2d::read_file(song());
  const std::string from_memory = first.choreograph_memory(bytes.data(), bytes.size(), song()).json();
  CHECK(from_memory == ref.json());

  const int n_threads = 4;
  std::vector<std::string> got(n_threads);
  std::vector<std::thread> threads;
  for (int t = 0; t < n_threads; ++t)
    threads.emplace_back([&, t] {
      m2d::api::Context ctx(model, &o);
      for (int rep = 0; rep < 2; ++rep) {
        std::string j = t % 2 ? ctx.choreograph_memory(bytes.data(), bytes.size(), song()).json()
                              : ctx.choreograph_file(song()).json();
        if (rep == 0 || j != got[t]) got[t] = rep == 0 ? j : "differs between repetitions";
      }
    });
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < n_threads; ++t) {
    CAPTURE(t);
    CHECK(got[t] == ref.json());
  }
}
