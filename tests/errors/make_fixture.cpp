// m2d-errors-fixture DIR: the valid inputs the bad-input matrix starts from, made with the
// engine's own writers so that they match this build: DIR/model.m2dw (small_model_config with
// K = 3, dance ids "d0".."d2", a uniform transition matrix; random weights, fixed seed) and
// DIR/library/ (library.json + three 13-joint clips the model's ids refer to).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "dance/library.h"
#include "nets/model_config.h"
#include "nets/weight_file.h"

namespace {

constexpr int kClasses = 3;

void write_model(const std::string& path) {
  m2d::ModelConfig c = m2d::small_model_config(kClasses);
  c.model_id = "errors-fixture";
  for (int i = 0; i < kClasses; ++i) {
    c.dance_ids.push_back("d" + std::to_string(i));
    c.dance_names.push_back("dance " + std::to_string(i));
    c.dance_beats.push_back(4);
  }
  std::mt19937 rng(10);
  std::normal_distribution<float> normal(0.f, 0.05f);
  m2d::WeightWriter w(c);
  for (const m2d::TensorSpec& t : m2d::expected_tensors(c)) {
    int64_t n = 1;
    for (int64_t d : t.shape) n *= d;
    std::vector<float> v(static_cast<size_t>(n));
    const bool variance = t.name.find("running_var") != std::string::npos;
    for (float& f : v) f = variance ? 1.f : normal(rng);
    w.add(t.name, t.shape, v.data());
  }
  std::vector<float> m(kClasses * kClasses, 1.f / kClasses);
  w.add("transition", {kClasses, kClasses}, m.data());
  w.write(path);
}

void write_library(const std::string& dir) {
  std::filesystem::create_directories(dir);
  const auto& joints = m2d::coco13_joint_names();
  std::string j = "{\"format\": \"m2d-dance-library\", \"version\": 1, \"name\": \"errors-fixture\",\n"
                  " \"skeleton\": {\"name\": \"coco13\", \"joints\": [";
  for (size_t i = 0; i < joints.size(); ++i) j += (i ? ", \"" : "\"") + joints[i] + "\"";
  j += "]},\n \"phrases\": [\n";
  const int frames = 61, fps = 30;  // 2 s, 4 beats at 120 BPM
  for (int p = 0; p < kClasses; ++p) {
    std::vector<float> pos(static_cast<size_t>(frames) * 13 * 3);
    for (int f = 0; f < frames; ++f)
      for (int k = 0; k < 13; ++k) {
        float* x = &pos[(static_cast<size_t>(f) * 13 + k) * 3];
        x[0] = 0.1f * k + 0.05f * std::sin(0.2f * f * (p + 1));
        x[1] = 1.7f - 0.12f * k;
        x[2] = 0.02f * std::cos(0.3f * f);
      }
    const std::string clip = "clip" + std::to_string(p) + ".npy";
    m2d::npy_write_f32(dir + "/" + clip, pos.data(), {frames, 13, 3});
    j += std::string(p ? ",\n" : "") + "  {\"id\": \"d" + std::to_string(p) + "\", \"style\": \"test\", \"beats\": 4, \"clip\": \"" +
         clip + "\", \"frame_rate\": " + std::to_string(fps) + ", \"beat_times\": [0, 0.5, 1.0, 1.5, 2.0]}";
  }
  j += "\n ]}\n";
  m2d::write_file_atomic(dir + "/library.json", j);
  m2d::DanceLibrary::load(dir);  // a fixture this build can't load would fail every case
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: m2d-errors-fixture DIR\n");
    return 2;
  }
  try {
    const std::string dir = argv[1];
    std::filesystem::create_directories(dir);
    write_model(dir + "/model.m2dw");
    m2d::WeightFile::open(dir + "/model.m2dw");
    write_library(dir + "/library");
  } catch (const m2d::Error& e) {
    std::fprintf(stderr, "m2d-errors-fixture: %s\n", e.what());
    return m2d::exit_code(e.status());
  }
  return 0;
}
