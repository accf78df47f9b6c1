// m2d-server: the engine behind HTTP, built only on the public C API (m2d.hpp). docs/server.md
// is the user's guide: every option, endpoint, status code, metric and signal.
//
//   POST /v1/choreography[?name=song]  the audio file: the raw body (any Content-Type) or a
//                                      multipart/form-data file field; 200 the choreography
//   GET  /v1/info                      server version, model and library (id, file, checksum)
//   GET  /v1/health                    liveness: 200 while the process serves
//   GET  /v1/ready                     readiness: 200 once the model is loaded, until a drain
//   GET  /metrics                      Prometheus text format
//
// Layers: http_guard (connections, deadlines, caps) → this file (admission, routes, logs) →
// inference_pool (the engine, on threads of its own). Errors are {"error", "status",
// "request_id"}; no response carries a stack trace, an exception's text from outside the engine,
// or a path of this machine.
#include <httplib.h>
#include <malloc.h>
#include <openssl/crypto.h>
#include <openssl/sha.h>
#include <pthread.h>
#include <strings.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cctype>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <future>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "http_guard.h"
#include "inference_pool.h"
#include "common/version.h"  // header-only parts: the format versions
#include "m2d.hpp"
#include "metrics.h"
#include "options.h"

namespace m2d_server {
namespace {

using json = nlohmann::ordered_json;

// Exit codes, as the other tools' (docs/errors.md).
constexpr int kExitBadArgument = 2, kExitBadFile = 3, kExitIo = 4, kExitInternal = 70;
constexpr size_t kMultipartSlackBytes = 64 * 1024;  // boundaries and part headers beyond the file
constexpr int kRequestIdMax = 64;

// ---------------------------------------------------------------------------------------------
// Small helpers

std::string base_name(std::string p) {
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const size_t slash = p.find_last_of('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

// Engine messages name the song (the cleaned upload name); a path of this machine should never
// be in one, but a message is scrubbed anyway: every absolute path keeps only its last part.
std::string scrub_paths(const std::string& message) {
  static const std::regex kPath("(/[^\\s/:'\"]+)+/([^\\s/:'\"]+)");
  return std::regex_replace(message, kPath, "$2");
}

// A song name is echoed into the JSON; keep it to a harmless alphabet.
std::string clean_name(const std::string& raw) {
  std::string out;
  for (char c : raw)
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') out += c;
  if (out.empty()) out = "upload";
  return out.substr(0, 128);
}

std::string stem(const std::string& filename) {
  const std::string b = base_name(filename);
  const size_t dot = b.find_last_of('.');
  return dot == std::string::npos || dot == 0 ? b : b.substr(0, dot);
}

std::string iso_time_now() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const long ms = static_cast<long>(std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03ldZ", buf, ms);
  return out;
}

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

void log_line(const json& j) {
  const std::string line = dump(j) + "\n";
  std::fwrite(line.data(), 1, line.size(), stderr);  // one call: lines of threads never mix
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

int http_status_for(m2d_status s) {
  switch (s) {
    case M2D_STATUS_BAD_ARGUMENT: case M2D_STATUS_BAD_FILE: return 400;
    case M2D_STATUS_UNSUPPORTED: return 415;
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

// ---------------------------------------------------------------------------------------------
// Identities: what a client learns about the model and library, never where they live.

struct Identity {
  std::string id, file, checksum;
  json to_json() const { return json{{"id", id}, {"file", file}, {"checksum", checksum}}; }
};

// The engine's own names for them (m2d_model_identity_json), as its choreographies carry them.
std::pair<Identity, Identity> identities(const m2d::api::Model& model) {
  const json j = json::parse(m2d_model_identity_json(model.get()));
  auto one = [&](const char* key) {
    const json& r = j.at(key);
    return Identity{r.at("id").get<std::string>(), r.at("file").get<std::string>(), r.at("checksum").get<std::string>()};
  };
  return {one("model"), one("library")};
}

// ---------------------------------------------------------------------------------------------
// Bearer tokens, compared in constant time: SHA-256 of both sides (the length of the secret
// does not show), CRYPTO_memcmp, and every stored token compared every time.

class Tokens {
 public:
  // Throws std::runtime_error with a message naming the file.
  void load(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot read the token file");
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
      size_t b = 0;
      while (b < line.size() && std::isspace(static_cast<unsigned char>(line[b]))) ++b;
      line = line.substr(b);
      if (line.empty() || line[0] == '#') continue;
      if (line.size() < 16)
        throw std::runtime_error(path + ": line " + std::to_string(n) + ": a token must have at least 16 characters (openssl rand -hex 32 makes one)");
      digests_.push_back(digest(line));
    }
    if (digests_.empty()) throw std::runtime_error(path + ": no token in the file (one a line, '#' starts a comment)");
  }
  bool enabled() const { return !digests_.empty(); }
  bool accepts(const std::string& token) const {
    const auto d = digest(token);
    int ok = 0;
    for (const auto& s : digests_) ok |= CRYPTO_memcmp(d.data(), s.data(), d.size()) == 0;
    return ok != 0;
  }

 private:
  static std::array<unsigned char, SHA256_DIGEST_LENGTH> digest(const std::string& s) {
    std::array<unsigned char, SHA256_DIGEST_LENGTH> d{};
    SHA256(reinterpret_cast<const unsigned char*>(s.data()), s.size(), d.data());
    return d;
  }
  std::vector<std::array<unsigned char, SHA256_DIGEST_LENGTH>> digests_;
};

// ---------------------------------------------------------------------------------------------
// Routes

enum class Route { choreography, info, health, ready, metrics, other };

struct RouteInfo {
  Route route;
  const char* path;
  const char* allow;  // the methods, as the Allow header lists them
  bool api;           // needs the token whenever --token-file is given
};

constexpr RouteInfo kRoutes[] = {
    {Route::choreography, "/v1/choreography", "POST", true},
    {Route::info, "/v1/info", "GET, HEAD", true},
    {Route::health, "/v1/health", "GET, HEAD", false},
    {Route::ready, "/v1/ready", "GET, HEAD", false},
    {Route::metrics, "/metrics", "GET, HEAD", false},
};

const RouteInfo* route_of(const std::string& path) {
  for (const RouteInfo& r : kRoutes)
    if (path == r.path) return &r;
  return nullptr;
}

bool method_allowed(const RouteInfo& r, const std::string& method) {
  if (r.route == Route::choreography) return method == "POST";
  return method == "GET" || method == "HEAD";
}

// An upload as it arrives: the raw body, or one file field of a multipart form. Counts decoded
// bytes (after any Content-Encoding) against the limit, so a small compressed body cannot
// unpack into a large one.
struct Upload {
  size_t limit = 0, total = 0;
  bool multipart = false, have_file = false, in_file = false, too_large = false;
  std::string bytes, filename;

  bool add(const char* d, size_t n) {
    total += n;
    if (total > limit) {
      too_large = true;
      return false;
    }
    if (in_file) bytes.append(d, n);
    return true;
  }
  bool begin_part(const httplib::MultipartFormData& part) {
    in_file = !have_file && (part.name == "audio" || part.name == "file" || !part.filename.empty());
    if (in_file) {
      have_file = true;
      filename = part.filename;
    }
    return true;
  }
};

// ---------------------------------------------------------------------------------------------
// The service

class Service {
 public:
  explicit Service(const ServerOptions& o)
      : o_(o), server_(o.limits, hooks()), request_prefix_(random_prefix()) {
    if (!o_.token_file.empty()) tokens_.load(o_.token_file);
    server_.set_payload_max_length(o_.max_body_bytes() + kMultipartSlackBytes);
    server_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      return admit(req, res) ? httplib::Server::HandlerResponse::Unhandled : httplib::Server::HandlerResponse::Handled;
    });
    server_.set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
      return admit(req, res) ? 100 : res.status;
    });
    server_.set_error_handler([this](const httplib::Request& req, httplib::Response& res) { fill_error(req, res); });
    server_.set_exception_handler([this](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
      error(res, 500, "internal", "internal error; the access log has this request id");
    });
    // cpp-httplib calls the post-routing handler after the error handler, just before it writes
    // the response, and the logger after the write.
    server_.set_post_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      count_answer(req.path, res.status);
    });
    server_.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
      access(req.method, req.path, res.status);
    });
    server_.Post("/v1/choreography", [this](const httplib::Request& req, httplib::Response& res,
                                            const httplib::ContentReader& reader) { choreography(req, res, reader); });
    server_.Get("/v1/info", [this](const httplib::Request&, httplib::Response& res) { info(res); });
    server_.Get("/v1/health", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(dump(json{{"ok", true}, {"ready", ready()}, {"draining", server_.draining()}}) + "\n",
                      "application/json");
    });
    server_.Get("/v1/ready", [this](const httplib::Request&, httplib::Response& res) {
      if (ready()) return res.set_content("{\"ready\": true}\n", "application/json");
      error(res, 503, "not_ready", server_.draining() ? "draining: the server is shutting down" : "the model is still loading");
    });
    server_.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
      res.set_content(metrics_.render(gauges()), "text/plain; version=0.0.4; charset=utf-8");
    });
  }

  // Binds (port 0: any free one); returns the port, or -1.
  int bind() {
    if (o_.port == 0) return server_.bind_to_any_port(o_.host);
    return server_.bind_to_port(o_.host, o_.port) ? o_.port : -1;
  }

  // Opens the model and starts the workers (on the loader thread while the server already
  // answers /v1/health). Returns an exit code: 0, or the failure's, after logging it.
  int load() {
    try {
      const m2d_precision asked = o_.precision == "bf16"   ? M2D_PRECISION_BF16
                                  : o_.precision == "int8" ? M2D_PRECISION_INT8
                                                           : M2D_PRECISION_FP32;
      model_ = std::make_unique<m2d::api::Model>(o_.model_path, o_.library_dir, asked);
      if (model_->precision() != asked)
        std::fprintf(stderr, "m2d-server: precision %s: this CPU has no %s; running fp32\n", o_.precision.c_str(),
                     asked == M2D_PRECISION_INT8 ? "AVX-512 VNNI" : "AVX-512 BF16");
      std::tie(model_id_, library_id_) = identities(*model_);
      m2d_context_options options;
      m2d_context_options_default(&options);
      options.threads = o_.threads;
      options.beats = o_.beats == "librosa" ? M2D_BEATS_LIBROSA : M2D_BEATS_M2D;
      pool_ = std::make_unique<InferencePool>(*model_, o_.workers, o_.queue, options);
      loaded_ = true;
      log_line(json{{"time", iso_time_now()}, {"event", "ready"}, {"model", model_id_.to_json()},
                    {"library", library_id_.to_json()}, {"workers", o_.workers}, {"threads", o_.threads}});
      return 0;
    } catch (const m2d::api::api_error& e) {
      std::fprintf(stderr, "m2d-server: %s\n", e.what());
      return e.status() == M2D_STATUS_IO_ERROR ? kExitIo : e.status() == M2D_STATUS_BAD_ARGUMENT ? kExitBadArgument : kExitBadFile;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "m2d-server: loading the model: %s\n", e.what());
      return kExitInternal;
    }
  }

  void serve() { server_.listen_after_bind(); }
  void begin_drain() {
    server_.begin_drain();
    log_line(json{{"time", iso_time_now()}, {"event", "drain"}, {"connections", server_.open_connections()}});
  }
  // Stops accepting (once the listener runs); true once it was stopped.
  bool stop_listening() {
    if (!server_.is_running()) return false;
    server_.stop();
    return true;
  }
  int in_flight() const { return server_.open_connections(); }
  void finish_workers() { pool_.reset(); }

 private:
  bool ready() const { return loaded_ && !server_.draining(); }

  ConnectionHooks hooks() {
    ConnectionHooks h;
    h.refused = [this](const std::string& remote) {
      metrics_.connection_refused();
      const std::string id = next_request_id();
      if (o_.access_log)
        log_line(json{{"time", iso_time_now()}, {"event", "refused"}, {"request_id", id}, {"remote", remote},
                      {"status", 503}, {"error", "busy"}});
      const std::string message = "too many open connections (--max-connections " +
                                  std::to_string(o_.limits.max_connections) + "); retry later";
      return std::make_pair(error_body("busy", message, id), id);
    };
    h.timed_out_unanswered = [this](ConnectionStream& s) {
      if (s.request_id.empty()) s.request_id = next_request_id();
      const std::string message = std::string("the request line and headers took longer than --header-timeout (") +
                                  format_seconds(o_.limits.header_seconds) + ")";
      write_raw_response(s.socket(), 408, error_body("timeout", message, s.request_id), s.request_id,
                         o_.limits.write_seconds);
      s.error_status = "timeout";
      access("", "", 408);
    };
    h.request_id = [this](const httplib::Request& req) {
      const std::string given = req.get_header_value("X-Request-Id");
      bool ok = !given.empty() && given.size() <= kRequestIdMax;
      for (char c : given) ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.');
      return ok ? given : next_request_id();
    };
    return h;
  }

  static std::string random_prefix() {
    std::random_device rd;
    char buf[16];
    std::snprintf(buf, sizeof buf, "%08x", static_cast<unsigned>(rd()));
    return buf;
  }
  std::string next_request_id() {
    char buf[32];
    std::snprintf(buf, sizeof buf, "-%06llx", static_cast<unsigned long long>(++request_counter_));
    return request_prefix_ + buf;
  }
  static std::string format_seconds(double s) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g s", s);
    return buf;
  }

  ConnectionStream& stream() {
    // Handlers run on the connection's thread, which the guard has registered.
    ConnectionStream* s = server_.current();
    if (!s) throw std::logic_error("no connection on this thread");
    return *s;
  }

  std::string error_body(const std::string& status, const std::string& message, const std::string& id) {
    return dump(json{{"error", message}, {"status", status}, {"request_id", id}}) + "\n";
  }
  void error(httplib::Response& res, int http, const std::string& status, const std::string& message) {
    ConnectionStream& s = stream();
    res.status = http;
    s.error_status = status;
    res.set_content(error_body(status, message, s.request_id), "application/json");
  }

  // The checks before a body is read (also answers Expect: 100-continue): route, method,
  // token, drain, model, length. A refusal leaves the body unread, so the connection closes.
  bool admit(const httplib::Request& req, httplib::Response& res) {
    ConnectionStream& s = stream();
    s.begin_body();
    if (!res.has_header("X-Request-Id")) res.set_header("X-Request-Id", s.request_id);  // admit runs twice with Expect
    const bool has_body = req.has_header("Content-Length") ? req.get_header_value("Content-Length") != "0"
                                                             : req.has_header("Transfer-Encoding");
    auto refuse = [&](int http, const char* status, const std::string& message) {
      if (has_body && !s.close_after_response) {
        s.close_after_response = true;
        res.set_header("Connection", "close");
      }
      error(res, http, status, message);
      return false;
    };
    const RouteInfo* r = route_of(req.path);
    if (!r)
      return refuse(404, "not_found",
                    "no such endpoint: " + req.method + " " + req.path +
                        "; the endpoints are POST /v1/choreography, GET /v1/info, /v1/health, /v1/ready, /metrics");
    if (!method_allowed(*r, req.method)) {
      res.set_header("Allow", r->allow);
      return refuse(405, "method_not_allowed", req.method + " " + r->path + " is not served; use " + r->allow);
    }
    if (tokens_.enabled() && (r->api || o_.protect_ops)) {
      const std::string auth = req.get_header_value("Authorization");
      const char* why = nullptr;
      if (auth.empty()) {
        why = "missing Authorization header: send Authorization: Bearer <token>";
      } else if (auth.size() < 7 || strncasecmp(auth.c_str(), "Bearer ", 7) != 0) {
        why = "the Authorization header must use the Bearer scheme: Authorization: Bearer <token>";
      } else if (!tokens_.accepts(auth.substr(7))) {
        why = "the bearer token is not valid";
      }
      if (why) {
        res.set_header("WWW-Authenticate", "Bearer realm=\"m2d\"");
        return refuse(401, "unauthorized", why);
      }
    }
    if (r->route != Route::choreography) return true;
    if (server_.draining()) return refuse(503, "draining", "the server is shutting down; send the song to another instance");
    if (!loaded_) return refuse(503, "not_ready", "the model is still loading; retry once /v1/ready answers 200");
    if (req.has_header("Content-Encoding")) {
      const std::string e = req.get_header_value("Content-Encoding");
      if (e != "gzip" && e != "deflate" && e != "br" && e != "identity")
        return refuse(415, "unsupported_media_type", encoding_message(e));
    }
    if (!req.has_header("Content-Length") && !req.has_header("Transfer-Encoding"))
      return refuse(411, "length_required",
                    "POST /v1/choreography needs the audio file as its body, with a Content-Length "
                    "(curl --data-binary @song.ogg) or as a multipart form (curl -F audio=@song.ogg)");
    if (req.has_header("Content-Length")) {
      const std::string v = req.get_header_value("Content-Length");
      unsigned long long n = 0;
      const bool number = !v.empty() && v.size() <= 19 && v.find_first_not_of("0123456789") == std::string::npos;
      if (number) n = std::stoull(v);
      if (!number) return refuse(400, "bad_request", "Content-Length '" + v.substr(0, 32) + "' is not a byte count");
      if (n == 0) return refuse(400, "bad_argument", "empty body: POST the audio file's bytes (curl --data-binary @song.ogg)");
      const size_t limit = o_.max_body_bytes() + (req.is_multipart_form_data() ? kMultipartSlackBytes : 0);
      if (n > limit) return refuse(413, "too_large", too_large_message(n));
    }
    return true;
  }

  static std::string encoding_message(const std::string& encoding) {
    return "Content-Encoding '" + encoding.substr(0, 32) +
           "' is not supported (gzip, deflate and br are); or send the file's bytes as they are";
  }

  std::string too_large_message(unsigned long long n) const {
    std::ostringstream m;
    m << "upload of " << n << " bytes is larger than --max-body-mb " << o_.max_body_mb << " (" << o_.max_body_bytes()
      << " bytes)";
    return m.str();
  }

  void choreography(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader) {
    ConnectionStream& s = stream();
    Upload up;
    up.limit = o_.max_body_bytes();
    up.multipart = req.is_multipart_form_data();
    if (req.has_header("Content-Length")) {
      const uint64_t n = req.get_header_value<uint64_t>("Content-Length");
      if (n <= up.limit) up.bytes.reserve(static_cast<size_t>(n));
    }
    bool read = false;
    if (up.multipart) {
      read = reader([&](const httplib::MultipartFormData& part) { return up.begin_part(part); },
                    [&](const char* d, size_t n) { return up.add(d, n); });
    } else {
      up.have_file = up.in_file = true;
      read = reader([&](const char* d, size_t n) { return up.add(d, n); });
    }
    s.end_body();
    if (!read) {
      s.close_after_response = true;
      res.set_header("Connection", "close");
      if (up.too_large) return error(res, 413, "too_large", too_large_message(up.total) + " (decoded)");
      if (s.timed_out()) {
        s.close_after_response = false;  // no linger for a client too slow to send
        std::ostringstream m;
        m << "the upload was too slow: " << up.total << " bytes arrived; after --body-timeout "
          << o_.limits.body_seconds << " s at least --body-min-rate " << o_.body_min_rate_kb << " KB/s must follow";
        return error(res, 408, "timeout", m.str());
      }
      if (res.status == 415)
        return error(res, 415, "unsupported_media_type", encoding_message(req.get_header_value("Content-Encoding")));
      if (res.status == 413) return error(res, 413, "too_large", too_large_message(up.total));
      if (up.multipart)
        return error(res, 400, "bad_request", "the multipart/form-data body is malformed (its boundary, a part's headers or its end)");
      return error(res, 400, "bad_request", "the body ended before its Content-Length, or its chunked encoding is malformed");
    }
    if (up.multipart && !up.have_file)
      return error(res, 400, "bad_argument", "the multipart form has no file field: send the audio as -F audio=@song.ogg");
    if (up.bytes.empty())
      return error(res, 400, "bad_argument", "empty body: POST the audio file's bytes (curl --data-binary @song.ogg)");

    std::string name = req.has_param("name") ? req.get_param_value("name") : "";
    if (name.empty() && !up.filename.empty()) name = stem(up.filename);
    name = clean_name(name);
    std::future<Outcome> done = pool_->submit(up.bytes, name);
    if (!done.valid()) {
      res.set_header("Retry-After", "1");
      return error(res, 503, "busy",
                   "every worker is busy and " + std::to_string(o_.queue) + " songs already wait (--queue); retry later");
    }
    const Outcome out = done.get();
    if (!out.ok) return error(res, http_status_for(out.status), status_text(out.status), scrub_paths(out.message));
    res.set_content(out.json, "application/json");  // names model and library by identity, no paths
  }

  void info(httplib::Response& res) {
    if (!loaded_) return error(res, 503, "not_ready", "the model is still loading");
    json j{{"server", "m2d-server"},
           {"version", m2d_version()},
           {"model", model_id_.to_json()},
           {"library", library_id_.to_json()},
           {"classes", model_->num_classes()},
           {"workers", o_.workers},
           {"queue", o_.queue},
           {"threads", o_.threads},
           {"max_body_bytes", o_.max_body_bytes()}};
    res.set_content(dump(j) + "\n", "application/json");
  }

  // Responses cpp-httplib made itself (a malformed request, a URI too long) get our shape.
  void fill_error(const httplib::Request&, httplib::Response& res) {
    ConnectionStream* s = server_.current();
    if (s && !res.has_header("X-Request-Id")) res.set_header("X-Request-Id", s->request_id);
    if (!res.body.empty() || !s) return;
    if (s->timed_out() && s->timed_out_phase() == Phase::headers) {
      return error(res, 408, "timeout",
                   "the request line and headers took longer than --header-timeout (" +
                       format_seconds(o_.limits.header_seconds) + ")");
    }
    switch (res.status) {
      case 414: return error(res, 414, "uri_too_long", "the request line is longer than 8192 bytes");
      case 413: return error(res, 413, "too_large", "the request body is larger than --max-body-mb allows");
      case 400: return error(res, 400, "bad_request", "malformed request line or headers");
      default: return error(res, res.status, "http", "the request could not be served");
    }
  }

  Gauges gauges() {
    Gauges g;
    g.connections_open = server_.open_connections();
    g.ready = ready();
    g.draining = server_.draining();
    if (loaded_) {  // pool_ is set before loaded_
      g.workers = pool_->workers();
      g.workers_busy = pool_->busy();
      g.queue_length = pool_->queued();
      g.songs_ok = pool_->songs_ok();
      g.songs_failed = pool_->songs_failed();
    }
    return g;
  }

  // A response about to be written: its count, latency and bytes in.
  void count_answer(const std::string& path, int status) {
    ConnectionStream* s = server_.current();
    if (!s || s->counted) return;
    s->counted = true;
    const double seconds = std::chrono::duration<double>(Clock::now() - s->request_start()).count();
    const RouteInfo* r = route_of(path);
    metrics_.record(r ? r->path : "other", status, seconds, s->request_bytes_in());
  }

  // A response written: its bytes out and the access log (answers that skipped the post-routing
  // handler, like the raw 408, are counted here).
  void access(const std::string& method, const std::string& path, int status) {
    ConnectionStream* s = server_.current();
    if (!s || s->logged) return;
    count_answer(path, status);
    s->logged = true;
    const double seconds = std::chrono::duration<double>(Clock::now() - s->request_start()).count();
    metrics_.sent(s->request_bytes_out());
    if (!o_.access_log) return;
    json j{{"time", iso_time_now()},     {"request_id", s->request_id}, {"method", method},
           {"path", path.substr(0, 256)}, {"status", status},           {"bytes_in", s->request_bytes_in()},
           {"bytes_out", s->request_bytes_out()}, {"latency_ms", std::round(seconds * 1e4) / 10}};
    std::string ip;
    int port = 0;
    s->get_remote_ip_and_port(ip, port);
    j["remote"] = ip;
    if (!s->error_status.empty()) j["error"] = s->error_status;
    log_line(j);
  }

  const ServerOptions& o_;
  GuardedServer server_;
  Metrics metrics_;
  Tokens tokens_;
  std::unique_ptr<m2d::api::Model> model_;
  std::unique_ptr<InferencePool> pool_;
  Identity model_id_, library_id_;
  std::atomic<bool> loaded_{false};
  const std::string request_prefix_;
  std::atomic<uint64_t> request_counter_{0};
};

bool write_port_file(const std::string& path, int port) {
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) return false;
  const bool ok = std::fprintf(f, "%d\n", port) > 0;
  if (std::fclose(f) != 0 || !ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace
}  // namespace m2d_server

int main(int argc, char** argv) {
  using namespace m2d_server;
  CLI::App app{"m2d-server: audio upload in, choreography JSON out (docs/server.md)"};
  ServerOptions o;
  add_options(app, o);
  app.set_version_flag("--version", m2d::version_text("m2d-server", m2d_version(), {m2d::kWeightFile, m2d::kDanceLibrary, m2d::kChoreography}),
                       "print the version and the file formats it uses, then exit");
  CLI11_PARSE(app, argc, argv);
  o.limits.body_min_bytes_per_second = o.body_min_rate_kb * 1024;
  if (!is_loopback(o.host) && o.token_file.empty() && !o.insecure) {
    std::fprintf(stderr,
                 "m2d-server: --host %s is reachable beyond this machine: give --token-file (clients then send "
                 "Authorization: Bearer <token>), or --insecure to serve it without one\n",
                 o.host.c_str());
    return kExitBadArgument;
  }

  // SIGTERM and SIGINT go to one thread that drains; every thread started below inherits the
  // mask. SIGPIPE: a client that hangs up is an error on its socket, not the end of the server.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  // glibc's allocator, tuned for a long-lived server whose big buffers (uploads, one song's
  // analysis) come and go on changing threads: a fixed mmap threshold, so that every big buffer
  // goes back to the system when freed (the default threshold rises after the first free and
  // keeps later ones in the heap), and few arenas, so that freed memory is reused rather than
  // kept in one arena per connection thread.
  mallopt(M_MMAP_THRESHOLD, 256 * 1024);
  mallopt(M_ARENA_MAX, 2);

  std::unique_ptr<Service> service;
  try {
    service = std::make_unique<Service>(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "m2d-server: %s\n", e.what());
    return kExitBadArgument;
  }
  const int bound = service->bind();
  if (bound < 0) {
    std::fprintf(stderr, "m2d-server: cannot listen on %s:%d\n", o.host.c_str(), o.port);
    return kExitIo;
  }
  std::fprintf(stderr, "m2d-server: listening on %s:%d, %d workers x %d threads\n", o.host.c_str(), bound, o.workers,
               o.threads);

  std::atomic<bool> finished{false};
  std::atomic<int> load_status{0};
  std::thread loader([&] {
    load_status = service->load();
    // The port file appears once the server is ready: scripts wait for it, probes for /v1/ready.
    if (load_status == 0 && !o.port_file.empty() && !write_port_file(o.port_file, bound)) {
      std::fprintf(stderr, "m2d-server: %s: cannot write the port file\n", o.port_file.c_str());
      load_status = kExitIo;
    }
    if (load_status != 0) {
      service->begin_drain();
      while (!finished && !service->stop_listening()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  std::thread signals([&] {
    const timespec slice{0, 100 * 1000 * 1000};
    bool draining = false, stopped = false;
    Clock::time_point deadline{};
    while (!finished) {
      const int sig = sigtimedwait(&stop_signals, nullptr, &slice);
      if (sig > 0 && draining) {
        std::fprintf(stderr, "m2d-server: second signal: exiting now\n");
        std::_Exit(1);
      }
      if (sig > 0) {
        draining = true;
        deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.drain_seconds));
        service->begin_drain();
      }
      if (draining && !stopped) stopped = service->stop_listening();
      if (draining && Clock::now() > deadline) {
        std::fprintf(stderr, "m2d-server: --drain-seconds %g passed with %d connections open: exiting\n", o.drain_seconds,
                     service->in_flight());
        std::fflush(stderr);
        std::_Exit(0);
      }
    }
  });
  service->serve();  // returns once stopped and every connection is done
  loader.join();
  service->finish_workers();
  finished = true;
  signals.join();
  return load_status;
}
