// m2d-server: a small HTTP front for the engine, built only on the public C API (m2d.hpp).
//
//   POST /v1/choreography?name=song   body: the audio file's bytes (any format libsndfile reads)
//        200 application/json         the choreography (docs/choreography.md)
//        400 bad audio or parameters, 413 body over --max-body-mb, 503 every worker busy and the
//        queue full (retry later), 500 internal error; errors are {"error": "...", "status": "..."}
//   GET  /v1/health                   200 {"ok": true, "workers": N, "busy": B}
//
// Concurrency: --workers contexts (one preallocated workspace each) on one shared model; at
// most --workers requests run at once, at most --queue more wait, the rest get 503 at once, so
// memory stays bounded under any load. Each context uses --threads OpenMP threads.
// Run with OMP_WAIT_POLICY=passive so idle OpenMP threads don't spin between requests.
#include <CLI/CLI.hpp>
#include <httplib.h>

#include <atomic>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "m2d.hpp"

namespace {

// A fixed set of contexts handed out one request at a time.
class ContextPool {
 public:
  ContextPool(const m2d::api::Model& model, int workers, int queue, const m2d_context_options& options)
      : queue_limit_(queue) {
    for (int i = 0; i < workers; ++i) contexts_.push_back(std::make_unique<m2d::api::Context>(model, &options));
    for (auto& c : contexts_) free_.push_back(c.get());
  }

  // Returns null when every context is busy and `queue` requests already wait.
  m2d::api::Context* acquire() {
    std::unique_lock<std::mutex> lock(mutex_);
    if (free_.empty() && waiting_ >= queue_limit_) return nullptr;
    ++waiting_;
    available_.wait(lock, [&] { return !free_.empty(); });
    --waiting_;
    m2d::api::Context* c = free_.back();
    free_.pop_back();
    return c;
  }
  void release(m2d::api::Context* c) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      free_.push_back(c);
    }
    available_.notify_one();
  }
  int size() const { return static_cast<int>(contexts_.size()); }
  int busy() {
    std::lock_guard<std::mutex> lock(mutex_);
    return size() - static_cast<int>(free_.size());
  }

 private:
  std::vector<std::unique_ptr<m2d::api::Context>> contexts_;
  std::vector<m2d::api::Context*> free_;
  std::mutex mutex_;
  std::condition_variable available_;
  int waiting_ = 0;
  const int queue_limit_;
};

std::string json_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(ch) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", ch);
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out;
}

void send_error(httplib::Response& res, int http_status, const std::string& status, const std::string& message) {
  res.status = http_status;
  res.set_content("{\"error\": \"" + json_escape(message) + "\", \"status\": \"" + status + "\"}\n", "application/json");
}

int http_status_for(m2d_status s) {
  switch (s) {
    case M2D_STATUS_BAD_ARGUMENT: case M2D_STATUS_BAD_FILE: case M2D_STATUS_UNSUPPORTED: return 400;
    case M2D_STATUS_OUT_OF_MEMORY: return 503;
    default: return 500;
  }
}

const char* status_text(m2d_status s) {
  switch (s) {
    case M2D_STATUS_OK: return "ok";
    case M2D_STATUS_BAD_ARGUMENT: return "bad_argument";
    case M2D_STATUS_BAD_FILE: return "bad_file";
    case M2D_STATUS_IO_ERROR: return "io_error";
    case M2D_STATUS_UNSUPPORTED: return "unsupported";
    case M2D_STATUS_OUT_OF_MEMORY: return "out_of_memory";
    default: return "internal";
  }
}

// A song name is echoed into the JSON; keep it to a harmless alphabet.
std::string clean_name(const std::string& raw) {
  std::string out;
  for (char c : raw)
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') out += c;
  if (out.empty()) out = "upload";
  return out.substr(0, 128);
}

httplib::Server* g_server_for_signal = nullptr;  // only the signal handler's way to stop the loop
void on_signal(int) {
  if (g_server_for_signal) g_server_for_signal->stop();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"m2d-server: audio upload in, choreography JSON out"};
  std::string model_path, library_dir, host = "127.0.0.1", port_file;
  int port = 8080, workers = 2, queue = 8, threads = 1;
  double max_body_mb = 64;
  app.add_option("--model", model_path, "weight file (.m2dw)")->required();
  app.add_option("--library", library_dir, "dance library folder")->required();
  app.add_option("--host", host, "address to listen on (default 127.0.0.1)");
  app.add_option("--port", port, "TCP port; 0 picks a free one (see --port-file)")->check(CLI::Range(0, 65535));
  app.add_option("--port-file", port_file, "write the port actually bound to this file");
  app.add_option("--workers", workers, "requests processed at once (one context each)")->check(CLI::Range(1, 256));
  app.add_option("--queue", queue, "requests allowed to wait for a worker; beyond that 503")->check(CLI::Range(0, 4096));
  app.add_option("--threads", threads, "OpenMP threads per worker")->check(CLI::Range(1, 256));
  app.add_option("--max-body-mb", max_body_mb, "largest upload accepted, MB (413 above)")->check(CLI::Range(0.001, 4096.0));
  std::string beats = "m2d";
  app.add_option("--beats", beats, "beat tracker: m2d or librosa")->check(CLI::IsMember({"m2d", "librosa"}));
  CLI11_PARSE(app, argc, argv);

  try {
    m2d::api::Model model(model_path, library_dir);
    m2d_context_options options;
    m2d_context_options_default(&options);
    options.threads = threads;
    options.beats = beats == "librosa" ? M2D_BEATS_LIBROSA : M2D_BEATS_M2D;
    ContextPool pool(model, workers, queue, options);

    httplib::Server server;
    server.set_payload_max_length(static_cast<size_t>(max_body_mb * 1024 * 1024));
    // workers + queue connections are served; the pool decides who runs and who gets 503.
    server.new_task_queue = [&] { return new httplib::ThreadPool(static_cast<size_t>(workers + queue + 1)); };

    server.Get("/v1/health", [&](const httplib::Request&, httplib::Response& res) {
      res.set_content("{\"ok\": true, \"workers\": " + std::to_string(pool.size()) + ", \"busy\": " +
                          std::to_string(pool.busy()) + "}\n",
                      "application/json");
    });
    server.Post("/v1/choreography", [&](const httplib::Request& req, httplib::Response& res) {
      if (req.body.empty()) return send_error(res, 400, "bad_argument", "empty body: POST the audio file's bytes");
      m2d::api::Context* ctx = pool.acquire();
      if (!ctx) return send_error(res, 503, "busy", "every worker is busy and the queue is full; retry later");
      try {
        const std::string name = clean_name(req.has_param("name") ? req.get_param_value("name") : "upload");
        m2d::api::Result r = ctx->choreograph_memory(req.body.data(), req.body.size(), name);
        pool.release(ctx);
        res.set_content(r.json(), "application/json");
      } catch (const m2d::api::api_error& e) {
        pool.release(ctx);
        send_error(res, http_status_for(e.status()), status_text(e.status()), e.what());
      } catch (...) {
        pool.release(ctx);
        send_error(res, 500, "internal", "unexpected failure");
      }
    });
    server.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      if (res.status == 413)
        send_error(res, 413, "too_large", "upload larger than --max-body-mb");
      else if (res.body.empty())
        send_error(res, res.status, "http", "no such endpoint: use POST /v1/choreography or GET /v1/health");
    });

    int bound = port;
    if (port == 0) {
      bound = server.bind_to_any_port(host);
    } else if (!server.bind_to_port(host, port)) {
      bound = -1;
    }
    if (bound < 0) {
      std::fprintf(stderr, "m2d-server: cannot listen on %s:%d\n", host.c_str(), port);
      return 4;
    }
    if (!port_file.empty()) {
      FILE* f = std::fopen(port_file.c_str(), "w");
      if (!f) {
        std::fprintf(stderr, "m2d-server: cannot write %s\n", port_file.c_str());
        return 4;
      }
      std::fprintf(f, "%d\n", bound);
      std::fclose(f);
    }
    std::fprintf(stderr, "m2d-server: listening on %s:%d, %d workers x %d threads\n", host.c_str(), bound, workers, threads);
    g_server_for_signal = &server;
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    server.listen_after_bind();
    return 0;
  } catch (const m2d::api::api_error& e) {
    std::fprintf(stderr, "m2d-server: %s\n", e.what());
    return e.status() == M2D_STATUS_IO_ERROR ? 4 : e.status() == M2D_STATUS_BAD_ARGUMENT ? 2 : 3;
  }
}
