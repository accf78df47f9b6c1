#include "common/profile.h"

#include <time.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace m2d {

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void Profile::add(const std::string& name, double wall, double cpu) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (Stage& s : stages_)
    if (s.name == name) {
      s.wall += wall;
      s.cpu += cpu;
      ++s.calls;
      return;
    }
  stages_.push_back({name, wall, cpu, 1});
}

std::vector<Profile::Stage> Profile::stages() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stages_;
}

std::string Profile::table(double total_wall) const {
  const std::vector<Stage> all = stages();
  std::string out;
  char line[160];
  std::snprintf(line, sizeof line, "%-16s %6s %9s %9s %8s %7s\n", "stage", "calls", "wall s", "CPU s", "CPU/wall",
                "wall %");
  out += line;
  double wall = 0, cpu = 0;
  for (const Stage& s : all) {
    std::snprintf(line, sizeof line, "%-16s %6d %9.4f %9.4f %8.2f %6.1f%%\n", s.name.c_str(), s.calls, s.wall, s.cpu,
                  s.wall > 0 ? s.cpu / s.wall : 0.0, total_wall > 0 ? 100.0 * s.wall / total_wall : 0.0);
    out += line;
    wall += s.wall;
    cpu += s.cpu;
  }
  std::snprintf(line, sizeof line, "%-16s %6s %9.4f %9.4f %8.2f %6.1f%%\n", "sum of stages", "", wall, cpu,
                wall > 0 ? cpu / wall : 0.0, total_wall > 0 ? 100.0 * wall / total_wall : 0.0);
  out += line;
  if (total_wall > 0) {
    std::snprintf(line, sizeof line, "%-16s %6s %9.4f\n", "job wall", "", total_wall);
    out += line;
  }
  return out;
}

Profile::Scope::Scope(Profile* profile, std::string name) : profile_(profile), name_(std::move(name)) {
  if (!profile_) return;
  wall0_ = wall_seconds();
  cpu0_ = process_cpu_seconds();
}

void Profile::Scope::stop() {
  if (!profile_) return;
  profile_->add(name_, wall_seconds() - wall0_, process_cpu_seconds() - cpu0_);
  profile_ = nullptr;
}

bool profile_requested_by_env() {
  const char* v = std::getenv("M2D_PROFILE");
  return v && *v && std::strcmp(v, "0") != 0;
}

}  // namespace m2d
