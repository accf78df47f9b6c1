// Per-stage wall and CPU time of one job (`m2d-infer --profile`, `M2D_PROFILE=1`). A Profile is
// owned by whoever runs the job (a tool, a pipeline call) and passed down by pointer; a null
// pointer means "not profiling" and costs one branch per stage. No global state: two jobs in one
// process keep two profiles.
//
// CPU time is the process's (CLOCK_PROCESS_CPUTIME_ID: every thread, OpenMP workers included), so
// CPU / wall near `threads` says a stage keeps its threads busy. With several songs in flight at
// once (m2d-infer over many songs) the stages of different songs overlap: the wall times then sum
// to more than the job's wall time and each CPU figure includes the other songs' work.
// Thread-safe: add() takes a lock, so songs running side by side may share one Profile.
#pragma once

#include <chrono>
#include <mutex>
#include <string>
#include <vector>

namespace m2d {

double process_cpu_seconds();  // CLOCK_PROCESS_CPUTIME_ID, seconds
double wall_seconds();         // steady clock, seconds since an arbitrary origin

class Profile {
 public:
  struct Stage {
    std::string name;
    double wall = 0, cpu = 0;  // seconds, summed over every call
    int calls = 0;
  };
  // Adds one measurement to `name` (created on first use, kept in first-use order).
  void add(const std::string& name, double wall, double cpu);
  std::vector<Stage> stages() const;
  // The table printed on stderr: stage, calls, wall s, CPU s, CPU/wall, share of the total wall;
  // `total_wall` (> 0) is the job's wall time for the share column and a closing line.
  std::string table(double total_wall) const;

  // Times from construction to stop() or destruction into `profile` (which may be null).
  class Scope {
   public:
    Scope(Profile* profile, std::string name);
    ~Scope() { stop(); }
    void stop();
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    Profile* profile_;
    std::string name_;
    double wall0_ = 0, cpu0_ = 0;
  };

 private:
  mutable std::mutex mutex_;
  std::vector<Stage> stages_;
};

// True when the environment asks for a profile (M2D_PROFILE set to anything but "" or "0"):
// the tools read it once in main(), never a library.
bool profile_requested_by_env();

}  // namespace m2d
