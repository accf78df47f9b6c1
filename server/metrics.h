// m2d-server's /metrics: counters and a latency histogram, rendered in the Prometheus text
// exposition format (version 0.0.4). Routes are the server's own few paths or "other", so a
// client cannot grow the label set by asking for random paths.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>

namespace m2d_server {

// Values sampled at scrape time.
struct Gauges {
  int workers = 0, workers_busy = 0, queue_length = 0, connections_open = 0;
  bool ready = false, draining = false;
  uint64_t songs_ok = 0, songs_failed = 0;
};

class Metrics {
 public:
  // Upper bounds of the latency histogram's buckets, seconds (+Inf is implied).
  static constexpr std::array<double, 12> kBuckets{0.005, 0.025, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120};

  // One answered request, counted when its response is ready to send, before a byte of it is
  // written: a client that has read a response and then scrapes /metrics finds it counted.
  void record(const std::string& route, int status, double seconds, uint64_t bytes_in);
  // The bytes a response took once written (lags record() by the write).
  void sent(uint64_t bytes_out);
  void connection_refused();
  std::string render(const Gauges& g) const;

 private:
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> counts{};  // not cumulative; render() sums
    uint64_t count = 0;
    double sum = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, int>, uint64_t> requests_;  // (route, status) -> count
  std::map<std::string, Histogram> latency_;                   // route -> histogram
  uint64_t bytes_in_ = 0, bytes_out_ = 0, refused_ = 0;
};

}  // namespace m2d_server
