// The connection layer of m2d-server: cpp-httplib's request parsing and routing, on a socket
// loop of our own that holds every connection to deadlines and caps.
//
// cpp-httplib serves each connection on one thread of a pool, start to end; a client that sends
// slowly holds that thread. Its own read timeout applies to each recv(), so a client trickling a
// byte every few seconds holds a thread forever. Here every phase of a request has a deadline:
//   idle     waiting for a request's first byte: --idle-timeout (keep-alive), the first request
//            of a connection --header-timeout; ends early when the server drains;
//   headers  from the request's first byte to the end of its headers: --header-timeout;
//   body     from the end of the headers: --body-timeout to the first bytes, then on average at
//            least --body-min-rate (deadline = start + body_timeout + received / min_rate);
//   response the whole answer must be taken by the client within --write-timeout of its first
//            byte.
// At most --max-connections connections are served at once (one thread each); the listener
// answers the next one 503 at once and closes it, so the kernel's backlog never fills with
// clients that wait for a thread. Inference runs on threads of its own (inference_pool.h), so a
// slow client holds a connection thread, never an inference worker.
#pragma once

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace m2d_server {

using Clock = std::chrono::steady_clock;

struct ConnectionLimits {
  double header_seconds = 10;       // request line + headers, from the request's first byte
  double body_seconds = 10;         // time to the body's first bytes; grace before the rate counts
  double body_min_bytes_per_second = 32 * 1024;
  double write_seconds = 10;        // longest wait for room to send
  double idle_seconds = 5;          // keep-alive: longest wait for the next request
  int keep_alive_max = 100;         // requests served on one connection
  int max_connections = 128;        // connections served at once; the next gets 503
  double linger_seconds = 2;        // after refusing an unread body: read it away this long
};

enum class Phase { idle, headers, body, handler };
const char* phase_name(Phase p);

// A socket as cpp-httplib's Stream, with the deadlines above. Buffered: cpp-httplib reads the
// request line and headers a byte at a time.
class ConnectionStream : public httplib::Stream {
 public:
  ConnectionStream(int fd, const ConnectionLimits& limits, const std::atomic<bool>& draining);

  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* ptr, size_t size) override;
  ssize_t write(const char* ptr, size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override;
  void get_local_ip_and_port(std::string& ip, int& port) const override;
  int socket() const override { return fd_; }

  // Idle phase: true once a request's first byte has arrived within `seconds`; false on the
  // deadline, a closed peer or a drain.
  bool wait_request(double seconds);
  void begin_request();  // the headers phase; resets the per-request counters
  void begin_body();     // the headers are complete
  void end_body();       // the body is read (or abandoned)

  Phase phase() const { return phase_; }
  bool timed_out() const { return timed_out_; }
  Phase timed_out_phase() const { return timed_out_phase_; }
  Clock::time_point request_start() const { return request_start_; }
  uint64_t request_bytes_in() const { return request_bytes_in_; }
  uint64_t request_bytes_out() const { return request_bytes_out_; }
  // The request's id (set when its headers are read) and its response's state.
  std::string request_id;
  bool close_after_response = false;  // the body was left unread: close (after a linger)
  bool counted = false;               // the metrics have this request's answer
  bool logged = false;                // the access log has this request
  std::string error_status;           // the error body's "status", for the access log

 private:
  bool wait_for(short events, Clock::time_point deadline) const;
  Clock::time_point read_deadline() const;

  int fd_;
  const ConnectionLimits& limits_;
  const std::atomic<bool>& draining_;
  Phase phase_ = Phase::idle;
  bool timed_out_ = false;
  Phase timed_out_phase_ = Phase::idle;
  Clock::time_point request_start_{}, body_start_{};
  mutable bool writing_ = false;  // the response has begun (is_writable is const in Stream)
  mutable Clock::time_point write_start_{};
  uint64_t body_bytes_ = 0, request_bytes_in_ = 0, request_bytes_out_ = 0;
  std::vector<char> buf_;
  size_t buf_off_ = 0, buf_len_ = 0;
};

// A thread pool of max_connections threads that refuses, rather than queues, a connection
// beyond that: `refuse` runs the job on the listener's thread, which the server recognises.
class ConnectionQueue : public httplib::TaskQueue {
 public:
  // `active` counts the connections queued or being served (owned by the server: cpp-httplib
  // deletes the queue when it stops listening).
  ConnectionQueue(int threads, std::atomic<int>& active, std::function<void(std::function<void()>)> refuse);
  void enqueue(std::function<void()> fn) override;
  void shutdown() override;

 private:
  void work();
  std::function<void(std::function<void()>)> refuse_;
  std::vector<std::thread> threads_;
  std::deque<std::function<void()>> jobs_;
  std::mutex mutex_;
  std::condition_variable cond_;
  std::atomic<int>& active_;
  const int capacity_;
  bool stop_ = false;
};

// What the server layer above needs to know about connections.
struct ConnectionHooks {
  // Called for a connection refused at the cap, before it is answered 503 and closed: gives
  // the response's JSON body and request id.
  std::function<std::pair<std::string, std::string>(const std::string& remote)> refused;
  // Called for a request that ended without a response cpp-httplib wrote (a deadline passed
  // before the headers were complete); the raw 408 is already sent.
  std::function<void(ConnectionStream&)> timed_out_unanswered;
  // Fills `id` for a new request (the request's headers are parsed).
  std::function<std::string(const httplib::Request&)> request_id;
};

class GuardedServer : public httplib::Server {
 public:
  GuardedServer(const ConnectionLimits& limits, ConnectionHooks hooks);
  ~GuardedServer() override;

  // The stream of the connection this thread serves; null on any other thread.
  ConnectionStream* current();
  int open_connections() const { return open_.load(); }
  void begin_drain() { draining_ = true; }
  bool draining() const { return draining_.load(); }
  const ConnectionLimits& limits() const { return limits_; }

 private:
  bool process_and_close_socket(socket_t sock) override;
  void refuse(int fd);
  void linger_close(int fd);

  const ConnectionLimits limits_;
  ConnectionHooks hooks_;
  std::atomic<bool> draining_{false};
  std::atomic<int> open_{0};
  std::atomic<std::thread::id> refusing_thread_{};
  std::mutex streams_mutex_;
  std::unordered_map<std::thread::id, ConnectionStream*> streams_;
};

// Writes a complete response on a socket cpp-httplib is not writing on (408 after a deadline,
// 503 at the connection cap); best effort, never blocks longer than `write_seconds`.
void write_raw_response(int fd, int status, const std::string& json_body, const std::string& request_id,
                        double write_seconds);

}  // namespace m2d_server
