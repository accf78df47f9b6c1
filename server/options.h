// m2d-server's options: one struct, one place that declares them to the command line
// (docs/server.md lists every one). A new option is a field here and a line in add_options().
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "http_guard.h"

namespace m2d_server {

struct ServerOptions {
  // The model.
  std::string model_path, library_dir;
  // Listening.
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string port_file;
  // Inference.
  int workers = 2, queue = 8, threads = 1;
  std::string precision = "fp32";  // fp32 | bf16 | int8 (docs/precision.md)
  std::string beats = "m2d";       // m2d | librosa (docs/beats.md)
  double max_body_mb = 64;
  // Slow and idle clients (http_guard.h).
  ConnectionLimits limits;
  double body_min_rate_kb = 32;  // KB/s; limits.body_min_bytes_per_second
  // Operations.
  double drain_seconds = 25;
  bool access_log = true;
  // Access.
  std::string token_file;
  bool protect_ops = false;  // ask for the token on /v1/health, /v1/ready and /metrics too
  bool insecure = false;     // allow a non-loopback address without --token-file

  size_t max_body_bytes() const { return static_cast<size_t>(max_body_mb * 1024 * 1024); }
};

inline void add_options(CLI::App& app, ServerOptions& o) {
  app.add_option("--model", o.model_path, "weight file (.m2dw)")->required();
  app.add_option("--library", o.library_dir, "dance library folder")->required();

  app.add_option("--host", o.host, "address to listen on (default 127.0.0.1); beyond loopback needs --token-file or --insecure");
  app.add_option("--port", o.port, "TCP port (default 8080); 0 picks a free one (see --port-file)")->check(CLI::Range(0, 65535));
  app.add_option("--port-file", o.port_file, "write the port actually bound to this file once the model is loaded");

  app.add_option("--workers", o.workers, "songs processed at once, one inference thread and context each (default 2)")
      ->check(CLI::Range(1, 256));
  app.add_option("--queue", o.queue, "songs allowed to wait for a worker; beyond that 503 (default 8)")->check(CLI::Range(0, 4096));
  app.add_option("--threads", o.threads, "OpenMP threads per worker (default 1)")->check(CLI::Range(1, 256));
  app.add_option("--precision", o.precision, "fp32 | bf16 | int8: the encoder's and predictor's arithmetic (default fp32; int8: a file from "
                 "m2d-convert quantize; docs/precision.md)")
      ->check(CLI::IsMember({"fp32", "bf16", "int8"}));
  app.add_option("--beats", o.beats, "beat tracker: m2d (downbeats, meter, phrases in bars; default) or librosa (earlier versions' beats and phrases)")
      ->check(CLI::IsMember({"m2d", "librosa"}));
  app.add_option("--max-body-mb", o.max_body_mb, "largest upload accepted, MB (default 64; 413 above)")
      ->check(CLI::Range(0.001, 4096.0));

  ConnectionLimits& l = o.limits;
  app.add_option("--header-timeout", l.header_seconds, "seconds for a request line and its headers (default 10; 408 after)")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--body-timeout", l.body_seconds, "seconds to the body's first bytes, the grace before --body-min-rate counts (default 10)")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--body-min-rate", o.body_min_rate_kb, "slowest average upload after the grace, KB/s (default 32; 408 below)")
      ->check(CLI::Range(0.001, 1e6));
  app.add_option("--write-timeout", l.write_seconds, "seconds the client has to read a whole response (default 10)")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--idle-timeout", l.idle_seconds, "seconds a kept-alive connection waits for its next request (default 5)")
      ->check(CLI::Range(0.1, 3600.0));
  app.add_option("--keep-alive-max", l.keep_alive_max, "requests served on one connection before it is closed (default 100)")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--max-connections", l.max_connections, "connections served at once, one thread each; the next gets 503 (default 128)")
      ->check(CLI::Range(1, 4096));

  app.add_option("--drain-seconds", o.drain_seconds, "on SIGTERM/SIGINT, how long in-flight requests may take to finish (default 25)")
      ->check(CLI::Range(0.0, 3600.0));
  app.add_flag("!--no-access-log", o.access_log, "no JSON-lines access log on stderr");

  app.add_option("--token-file", o.token_file, "file of bearer tokens, one a line (>= 16 characters); the API then needs Authorization: Bearer <token>");
  app.add_flag("--protect-ops", o.protect_ops, "ask for the token on /v1/health, /v1/ready and /metrics too");
  app.add_flag("--insecure", o.insecure, "allow --host beyond loopback without --token-file");
}

}  // namespace m2d_server
