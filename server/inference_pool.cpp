// m2d-server's inference workers (inference_pool.h).
#include "inference_pool.h"

#include <algorithm>

namespace m2d_server {

InferencePool::InferencePool(const m2d::api::Model& model, int workers, int queue, const m2d_context_options& options)
    : queue_limit_(queue) {
  for (int i = 0; i < workers; ++i) contexts_.push_back(std::make_unique<m2d::api::Context>(model, &options));
  for (auto& c : contexts_) threads_.emplace_back([this, ctx = c.get()] { work(*ctx); });
}

InferencePool::~InferencePool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cond_.notify_all();
  for (std::thread& t : threads_) t.join();
}

std::future<Outcome> InferencePool::submit(const std::string& audio, const std::string& name) {
  std::lock_guard<std::mutex> lock(mutex_);
  // A song waits only when no worker is idle; at most queue_limit_ such songs.
  if (static_cast<int>(jobs_.size()) >= idle_ + queue_limit_) return {};
  jobs_.push_back(Job{&audio, name, {}});
  std::future<Outcome> f = jobs_.back().done.get_future();
  cond_.notify_one();
  return f;
}

int InferencePool::queued() {
  std::lock_guard<std::mutex> lock(mutex_);
  return std::max(0, static_cast<int>(jobs_.size()) - idle_);
}

void InferencePool::work(m2d::api::Context& ctx) {
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      ++idle_;
      cond_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      --idle_;
      if (jobs_.empty()) return;  // stopping, nothing left
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    ++busy_;
    Outcome out;
    try {
      m2d::api::Result r = ctx.choreograph_memory(job.audio->data(), job.audio->size(), job.name);
      out.ok = true;
      out.json = r.json();
    } catch (const m2d::api::api_error& e) {
      out.status = e.status();
      out.message = e.what();
    } catch (const std::exception&) {
      out.status = M2D_STATUS_OUT_OF_MEMORY;  // only allocation can throw outside the C API here
      out.message = "out of memory";
    }
    --busy_;
    (out.ok ? songs_ok_ : songs_failed_)++;
    job.done.set_value(std::move(out));
  }
}

}  // namespace m2d_server
