// m2d-server's /metrics (metrics.h).
#include "metrics.h"

#include <cstdio>

namespace m2d_server {

namespace {

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

void header(std::string& out, const char* name, const char* type, const char* help) {
  out += "# HELP ";
  out += name;
  out += ' ';
  out += help;
  out += "\n# TYPE ";
  out += name;
  out += ' ';
  out += type;
  out += '\n';
}

void sample(std::string& out, const std::string& name, const std::string& labels, const std::string& value) {
  out += name;
  if (!labels.empty()) out += "{" + labels + "}";
  out += ' ' + value + '\n';
}

}  // namespace

void Metrics::record(const std::string& route, int status, double seconds, uint64_t bytes_in) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++requests_[{route, status}];
  Histogram& h = latency_[route];
  for (size_t i = 0; i < kBuckets.size(); ++i)
    if (seconds <= kBuckets[i]) {
      ++h.counts[i];
      break;
    }
  ++h.count;
  h.sum += seconds;
  bytes_in_ += bytes_in;
}

void Metrics::sent(uint64_t bytes_out) {
  std::lock_guard<std::mutex> lock(mutex_);
  bytes_out_ += bytes_out;
}

void Metrics::connection_refused() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++refused_;
}

std::string Metrics::render(const Gauges& g) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string out;
  header(out, "m2d_http_requests_total", "counter", "HTTP requests answered, by route and status code.");
  for (const auto& [key, n] : requests_)
    sample(out, "m2d_http_requests_total", "route=\"" + key.first + "\",code=\"" + std::to_string(key.second) + "\"",
           std::to_string(n));
  header(out, "m2d_http_request_duration_seconds", "histogram",
         "Time from a request's first byte until its response is ready to send, by route.");
  for (const auto& [route, h] : latency_) {
    uint64_t cumulative = 0;
    for (size_t i = 0; i < kBuckets.size(); ++i) {
      cumulative += h.counts[i];
      sample(out, "m2d_http_request_duration_seconds_bucket", "route=\"" + route + "\",le=\"" + number(kBuckets[i]) + "\"",
             std::to_string(cumulative));
    }
    sample(out, "m2d_http_request_duration_seconds_bucket", "route=\"" + route + "\",le=\"+Inf\"", std::to_string(h.count));
    sample(out, "m2d_http_request_duration_seconds_sum", "route=\"" + route + "\"", number(h.sum));
    sample(out, "m2d_http_request_duration_seconds_count", "route=\"" + route + "\"", std::to_string(h.count));
  }
  header(out, "m2d_http_received_bytes_total", "counter", "Bytes received in requests (headers and bodies).");
  sample(out, "m2d_http_received_bytes_total", "", std::to_string(bytes_in_));
  header(out, "m2d_http_sent_bytes_total", "counter", "Bytes sent in responses (headers and bodies).");
  sample(out, "m2d_http_sent_bytes_total", "", std::to_string(bytes_out_));
  header(out, "m2d_connections_open", "gauge", "Connections being served now.");
  sample(out, "m2d_connections_open", "", std::to_string(g.connections_open));
  header(out, "m2d_connections_refused_total", "counter", "Connections answered 503 at --max-connections.");
  sample(out, "m2d_connections_refused_total", "", std::to_string(refused_));
  header(out, "m2d_workers", "gauge", "Inference workers (--workers).");
  sample(out, "m2d_workers", "", std::to_string(g.workers));
  header(out, "m2d_workers_busy", "gauge", "Inference workers running a song now.");
  sample(out, "m2d_workers_busy", "", std::to_string(g.workers_busy));
  header(out, "m2d_queue_length", "gauge", "Songs waiting for a worker.");
  sample(out, "m2d_queue_length", "", std::to_string(g.queue_length));
  header(out, "m2d_songs_total", "counter", "Songs the engine ran, by outcome.");
  sample(out, "m2d_songs_total", "outcome=\"ok\"", std::to_string(g.songs_ok));
  sample(out, "m2d_songs_total", "outcome=\"error\"", std::to_string(g.songs_failed));
  header(out, "m2d_ready", "gauge", "1 when the model is loaded and the server is not draining.");
  sample(out, "m2d_ready", "", g.ready ? "1" : "0");
  header(out, "m2d_draining", "gauge", "1 after SIGTERM or SIGINT, while in-flight requests finish.");
  sample(out, "m2d_draining", "", g.draining ? "1" : "0");
  return out;
}

}  // namespace m2d_server
