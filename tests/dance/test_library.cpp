#include <doctest/doctest.h>

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "dance/library.h"
#include "test_helpers.h"

using namespace m2d;

namespace {

std::string error_of(const std::string& dir) {
  try {
    DanceLibrary::load(dir);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void edit(const std::string& dir, const std::function<void(nlohmann::json&)>& f) {
  nlohmann::json j = nlohmann::json::parse(read_file(dir + "/library.json"));
  f(j);
  write_file_atomic(dir + "/library.json", j.dump());
}

}  // namespace

TEST_CASE("dance library: a valid library loads with its clips") {
  const std::string dir = m2d_test::write_library("ok", {{"a", "salsa", 4}, {"b", "solo", 8, 0.4}});
  const DanceLibrary lib = DanceLibrary::load(dir);
  REQUIRE(lib.size() == 2);
  CHECK(lib.skeleton() == "coco13");
  CHECK(lib.phrase(1).id == "b");
  CHECK(lib.phrase(1).beats == 8);
  CHECK(lib.phrase(1).beat_times.size() == 9);
  CHECK(lib.phrase(0).data.joints == 13);
  CHECK(lib.phrase(0).data.frames == 76);  // (0.25 + 4 * 0.5 + 0.25) s at 30 fps, + 1
  CHECK(lib.find("b") == 1);
  CHECK(lib.find("zz") == -1);
}

TEST_CASE("dance library: every validation rule is a clear error") {
  const std::string dir = m2d_test::write_library("bad", {{"a"}, {"b"}, {"c"}});
  SUBCASE("duplicate ids") {
    edit(dir, [](nlohmann::json& j) { j["phrases"][2]["id"] = "a"; });
    const std::string msg = error_of(dir);
    CHECK(msg.find("phrases[2] ('a')") != std::string::npos);
    CHECK(msg.find("duplicate id, also used by phrases[0]") != std::string::npos);
  }
  SUBCASE("missing clip") {
    std::filesystem::remove(dir + "/clips/b.npy");
    const std::string msg = error_of(dir);
    CHECK(msg.find("phrases[1] ('b')") != std::string::npos);
    CHECK(msg.find("b.npy' not found") != std::string::npos);
  }
  SUBCASE("wrong clip shape") {
    const float zeros[2 * 12 * 3] = {};
    npy_write_f32(dir + "/clips/c.npy", zeros, {2, 12, 3});
    CHECK(error_of(dir).find("clip must be [frames >= 2, 13, 3]") != std::string::npos);
  }
  SUBCASE("beat times") {
    edit(dir, [](nlohmann::json& j) { j["phrases"][0]["beat_times"] = {0.1, 0.2}; });
    CHECK(error_of(dir).find("beat_times must hold beats + 1 = 5") != std::string::npos);
    edit(dir, [](nlohmann::json& j) { j["phrases"][0]["beat_times"] = {0.1, 0.2, 0.3, 0.3, 0.5}; });
    CHECK(error_of(dir).find("strictly increasing") != std::string::npos);
    edit(dir, [](nlohmann::json& j) { j["phrases"][0]["beat_times"] = {0.1, 0.2, 0.3, 0.4, 9.0}; });
    CHECK(error_of(dir).find("fall outside the clip") != std::string::npos);
  }
  SUBCASE("fields") {
    edit(dir, [](nlohmann::json& j) { j["phrases"][1]["beats"] = 0; });
    CHECK(error_of(dir).find("is not an integer in [1, 64]") != std::string::npos);
    edit(dir, [](nlohmann::json& j) { j["phrases"][1].erase("style"); j["phrases"][1]["beats"] = 4; });
    CHECK(error_of(dir).find("missing field 'style'") != std::string::npos);
    edit(dir, [](nlohmann::json& j) { j["phrases"][1]["style"] = "x"; j["phrases"][1]["skeleton"] = "daz43"; });
    CHECK(error_of(dir).find("differs from the library's 'coco13'") != std::string::npos);
    edit(dir, [](nlohmann::json& j) { j["version"] = 7; });
    CHECK(error_of(dir).find("version 7") != std::string::npos);
  }
  SUBCASE("not a library") {
    CHECK(error_of(dir + "/nowhere").find("not found") != std::string::npos);
    write_file_atomic(dir + "/library.json", "{ not json");
    CHECK(error_of(dir).find("not valid JSON") != std::string::npos);
  }
}

TEST_CASE("dance library: a model's K and dance ids must match") {
  const DanceLibrary lib = DanceLibrary::load(m2d_test::write_library("k", {{"a"}, {"b"}, {"c"}}));
  ModelConfig cfg = small_model_config(3);
  CHECK_NOTHROW(lib.check_model(cfg, "m.m2dw"));
  cfg.dance_ids = {"a", "b", "c"};
  CHECK_NOTHROW(lib.check_model(cfg, "m.m2dw"));
  cfg.dance_ids = {"a", "x", "c"};
  try {
    lib.check_model(cfg, "m.m2dw");
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(std::string(e.what()).find("dance id 1 is 'x'") != std::string::npos);
  }
  cfg = small_model_config(5);
  try {
    lib.check_model(cfg, "m.m2dw");
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.status() == Status::bad_argument);
    CHECK(std::string(e.what()).find("K = 5 dance phrases but library") != std::string::npos);
    CHECK(std::string(e.what()).find("has 3") != std::string::npos);
  }
}

TEST_CASE("dance library: the demo library (models/demo_library) loads and keeps its promises") {
  const DanceLibrary lib = DanceLibrary::load(std::string(M2D_SOURCE_DIR) + "/models/demo_library");
  CHECK(lib.size() >= 50);
  for (const DancePhrase& p : lib.phrases()) {
    CAPTURE(p.id);
    CHECK(p.beats >= 4);
    CHECK(p.beats <= 16);
    CHECK(p.frame_rate == 30);
    CHECK(!p.license.empty());
    // Padding on both sides for the crossfade, and a plausible dance tempo (40-240 per minute).
    CHECK(p.beat_times.front() > 0);
    CHECK(p.beat_times.back() < p.duration());
    const double period = (p.beat_times.back() - p.beat_times.front()) / p.beats;
    CHECK(period > 0.25);
    CHECK(period < 1.5);
  }
}
