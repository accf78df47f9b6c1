// Small synthetic dance libraries for the dance tests: clips whose beats are known exactly.
#pragma once

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/npy.h"
#include "dance/library.h"
#include "tests/temp_dir.h"

namespace m2d_test {

// A command's exit code and its stdout + stderr.
struct Ran {
  int rc = -1;
  std::string out;
};

inline Ran run(const std::string& cmd) {
  Ran r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

#ifdef M2D_BIN_DIR
inline std::string bin(const char* tool) { return std::string(M2D_BIN_DIR) + "/" + tool; }
#endif

inline std::string temp_dir(const std::string& name) { return scratch_dir("m2d_dance_", name); }

// A 13-joint clip at `fps` whose wrists and ankles swing between two poses and stop on each of
// `beat_times` (a half-cosine per beat interval): velocity 0 and acceleration peaks exactly on
// the beats. Positions are in body heights, pelvis at the origin, facing +z.
inline std::vector<float> swing_clip(const std::vector<double>& beat_times, double duration, float fps, float amplitude = 0.15f) {
  const int frames = static_cast<int>(std::floor(duration * fps)) + 1;
  static const float rest[13][3] = {{0, 0.55f, 0},     {-0.12f, 0.42f, 0}, {0.12f, 0.42f, 0}, {-0.2f, 0.22f, 0},
                                    {0.2f, 0.22f, 0},  {-0.25f, 0.05f, 0}, {0.25f, 0.05f, 0}, {-0.08f, 0, 0},
                                    {0.08f, 0, 0},     {-0.09f, -0.22f, 0}, {0.09f, -0.22f, 0}, {-0.1f, -0.45f, 0},
                                    {0.1f, -0.45f, 0}};
  std::vector<float> out(static_cast<size_t>(frames) * 13 * 3);
  for (int f = 0; f < frames; ++f) {
    const double t = f / static_cast<double>(fps);
    // Phase: beat index plus the fraction of the current interval; before the first and after
    // the last beat the pose rests.
    double phase = 0;
    if (t <= beat_times.front()) {
      phase = 0;
    } else if (t >= beat_times.back()) {
      phase = static_cast<double>(beat_times.size() - 1);
    } else {
      size_t i = 0;
      while (t >= beat_times[i + 1]) ++i;
      phase = i + (t - beat_times[i]) / (beat_times[i + 1] - beat_times[i]);
    }
    const int k = static_cast<int>(std::floor(phase));
    const double frac = phase - k;
    const double e = 0.5 - 0.5 * std::cos(M_PI * frac);  // ease in and out: stops on each beat
    const double s = (k % 2 == 0) ? e : 1 - e;            // 0 -> 1 -> 0 ...
    for (int j = 0; j < 13; ++j) {
      float* p = &out[(static_cast<size_t>(f) * 13 + j) * 3];
      p[0] = rest[j][0];
      p[1] = rest[j][1];
      p[2] = rest[j][2];
      if (j == 5 || j == 6) p[1] += static_cast<float>(amplitude * 2 * s), p[0] += static_cast<float>((j == 5 ? -1 : 1) * amplitude * s);
      if (j == 3 || j == 4) p[1] += static_cast<float>(amplitude * s);
      if (j == 0) p[1] -= static_cast<float>(0.2 * amplitude * s);
      if (j == 11) p[1] += static_cast<float>(0.5 * amplitude * s);
    }
  }
  return out;
}

struct TestPhrase {
  std::string id, style = "test";
  int beats = 4;
  double period = 0.5, pad = 0.25;  // s per beat; padding before the first and after the last
};

// Writes a library folder with one swing clip per phrase; returns the folder.
inline std::string write_library(const std::string& name, const std::vector<TestPhrase>& phrases, float fps = 30) {
  const std::string dir = temp_dir(name);
  std::filesystem::create_directories(dir + "/clips");
  nlohmann::json doc;
  doc["format"] = "m2d-dance-library";
  doc["version"] = 1;
  doc["name"] = name;
  doc["skeleton"] = {{"name", "coco13"}, {"joints", m2d::coco13_joint_names()}, {"parents", m2d::coco13_parents()}};
  doc["phrases"] = nlohmann::json::array();
  for (const TestPhrase& p : phrases) {
    std::vector<double> beats;
    for (int i = 0; i <= p.beats; ++i) beats.push_back(p.pad + i * p.period);
    const double dur = beats.back() + p.pad;
    const std::vector<float> clip = swing_clip(beats, dur, fps);
    const std::string file = "clips/" + p.id + ".npy";
    m2d::npy_write_f32(dir + "/" + file, clip.data(), {static_cast<int64_t>(clip.size() / 39), 13, 3});
    doc["phrases"].push_back({{"id", p.id}, {"name", "test " + p.id}, {"style", p.style}, {"beats", p.beats},
                              {"clip", file}, {"frame_rate", fps}, {"skeleton", "coco13"}, {"beat_times", beats}});
  }
  m2d::write_file_atomic(dir + "/library.json", doc.dump(1));
  return dir;
}

}  // namespace m2d_test
