// m2d-server's inference: --workers threads, each with its own m2d context (one preallocated
// workspace, its own OpenMP team) on one shared model, and a queue of at most --queue songs
// waiting for them. The connection threads read uploads and wait for results; they never run
// the engine, so a slow client never holds a worker, and OpenMP teams stay bound to the same
// few threads however many connections come and go.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "m2d.hpp"

namespace m2d_server {

struct Outcome {
  bool ok = false;
  std::string json;                        // the choreography when ok
  m2d_status status = M2D_STATUS_INTERNAL;  // otherwise the engine's status and message
  std::string message;
};

class InferencePool {
 public:
  // Creates `workers` contexts with `options` (throws m2d::api::api_error) and their threads.
  InferencePool(const m2d::api::Model& model, int workers, int queue, const m2d_context_options& options);
  ~InferencePool();  // finishes every queued song, then joins
  InferencePool(const InferencePool&) = delete;
  InferencePool& operator=(const InferencePool&) = delete;

  // Queues one song; `audio` must outlive the future. An invalid future when every worker is
  // busy and `queue` songs already wait (the caller answers 503).
  std::future<Outcome> submit(const std::string& audio, const std::string& name);

  int workers() const { return static_cast<int>(contexts_.size()); }
  int busy() const { return busy_.load(); }
  int queued();
  uint64_t songs_ok() const { return songs_ok_.load(); }
  uint64_t songs_failed() const { return songs_failed_.load(); }

 private:
  struct Job {
    const std::string* audio;
    std::string name;
    std::promise<Outcome> done;
  };
  void work(m2d::api::Context& ctx);

  std::vector<std::unique_ptr<m2d::api::Context>> contexts_;
  std::vector<std::thread> threads_;
  std::deque<Job> jobs_;
  std::mutex mutex_;
  std::condition_variable cond_;
  const int queue_limit_;
  int idle_ = 0;
  bool stop_ = false;
  std::atomic<int> busy_{0};
  std::atomic<uint64_t> songs_ok_{0}, songs_failed_{0};
};

}  // namespace m2d_server
