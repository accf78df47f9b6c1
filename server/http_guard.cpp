// The connection layer of m2d-server (http_guard.h): deadlines per request phase, the cap on
// open connections, keep-alive limits, lingering close.
#include "http_guard.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace m2d_server {

namespace {

constexpr size_t kReadBufferBytes = 16 * 1024;
constexpr int kDrainPollMs = 100;                 // how fast an idle connection notices a drain
constexpr uint64_t kLingerMaxBytes = 64u << 20;   // read away at most this much of a refused body

int ms_until(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(std::min<long long>(left, 1 << 30));
}

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// The numeric address and port of either end of a socket (get: getpeername or getsockname).
void socket_address(int fd, int (*get)(int, sockaddr*, socklen_t*), std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  char host[NI_MAXHOST] = "", serv[NI_MAXSERV] = "";
  if (get(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0 &&
      getnameinfo(reinterpret_cast<const sockaddr*>(&addr), len, host, sizeof host, serv, sizeof serv,
                  NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(serv);
  } else {
    ip.clear();
    port = 0;
  }
}

const char* reason_phrase(int status) {
  switch (status) {
    case 408: return "Request Timeout";
    case 503: return "Service Unavailable";
    default: return "Error";
  }
}

}  // namespace

const char* phase_name(Phase p) {
  switch (p) {
    case Phase::idle: return "idle";
    case Phase::headers: return "headers";
    case Phase::body: return "body";
    case Phase::handler: return "handler";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// ConnectionStream

ConnectionStream::ConnectionStream(int fd, const ConnectionLimits& limits, const std::atomic<bool>& draining)
    : fd_(fd), limits_(limits), draining_(draining), buf_(kReadBufferBytes) {}

bool ConnectionStream::wait_for(short events, Clock::time_point deadline) const {
  for (;;) {
    pollfd p{fd_, events, 0};
    const int r = ::poll(&p, 1, ms_until(deadline));
    if (r > 0) return true;  // readable, or an error/hang-up the next call reports
    if (r == 0) return false;
    if (errno != EINTR) return false;
  }
}

Clock::time_point ConnectionStream::read_deadline() const {
  switch (phase_) {
    case Phase::idle:
    case Phase::headers: return request_start_ + seconds(limits_.header_seconds);
    case Phase::body:
      return body_start_ + seconds(limits_.body_seconds) +
             seconds(static_cast<double>(body_bytes_) / limits_.body_min_bytes_per_second);
    case Phase::handler: return Clock::now() + seconds(limits_.body_seconds);
  }
  return Clock::now();
}

bool ConnectionStream::is_readable() const {
  return buf_off_ < buf_len_ || wait_for(POLLIN, read_deadline());
}

bool ConnectionStream::is_writable() const {
  // One deadline for the whole response, from its first write: a client that reads a byte
  // now and then cannot hold the connection by resetting a per-write timer.
  if (!writing_) {
    writing_ = true;
    write_start_ = Clock::now();
  }
  return wait_for(POLLOUT, write_start_ + seconds(limits_.write_seconds));
}

ssize_t ConnectionStream::read(char* ptr, size_t size) {
  if (buf_off_ >= buf_len_) {
    if (!wait_for(POLLIN, read_deadline())) {
      if (!timed_out_) timed_out_phase_ = phase_;
      timed_out_ = true;
      return -1;
    }
    ssize_t n;
    do n = ::recv(fd_, buf_.data(), buf_.size(), 0);
    while (n < 0 && errno == EINTR);
    if (n <= 0) return n;
    buf_off_ = 0;
    buf_len_ = static_cast<size_t>(n);
    request_bytes_in_ += static_cast<uint64_t>(n);
  }
  const size_t n = std::min(size, buf_len_ - buf_off_);
  std::memcpy(ptr, buf_.data() + buf_off_, n);
  buf_off_ += n;
  if (phase_ == Phase::body) body_bytes_ += n;
  return static_cast<ssize_t>(n);
}

ssize_t ConnectionStream::write(const char* ptr, size_t size) {
  if (!is_writable()) return -1;
  ssize_t n;
  do n = ::send(fd_, ptr, size, MSG_NOSIGNAL);
  while (n < 0 && errno == EINTR);
  if (n > 0) request_bytes_out_ += static_cast<uint64_t>(n);
  return n;
}

void ConnectionStream::get_remote_ip_and_port(std::string& ip, int& port) const {
  socket_address(fd_, ::getpeername, ip, port);
}

void ConnectionStream::get_local_ip_and_port(std::string& ip, int& port) const {
  socket_address(fd_, ::getsockname, ip, port);
}

bool ConnectionStream::wait_request(double wait_seconds) {
  phase_ = Phase::idle;
  if (buf_off_ < buf_len_) return true;  // a pipelined request is already here
  const Clock::time_point deadline = Clock::now() + seconds(wait_seconds);
  for (;;) {
    // Draining: serve a request that is already here (it is answered 503 and closed), wait for
    // no other.
    const bool drain = draining_;
    const Clock::time_point slice =
        drain ? Clock::now() : std::min(deadline, Clock::now() + std::chrono::milliseconds(kDrainPollMs));
    if (wait_for(POLLIN, slice)) {
      char probe;
      ssize_t n;
      do n = ::recv(fd_, &probe, 1, MSG_PEEK);
      while (n < 0 && errno == EINTR);
      return n > 0;  // 0: the client closed the connection
    }
    if (drain || Clock::now() >= deadline) return false;
  }
}

void ConnectionStream::begin_request() {
  phase_ = Phase::headers;
  request_start_ = Clock::now();
  timed_out_ = writing_ = false;
  body_bytes_ = request_bytes_in_ = request_bytes_out_ = 0;
  request_bytes_in_ = buf_len_ - buf_off_;  // bytes of this request already buffered
  request_id.clear();
  error_status.clear();
  close_after_response = counted = logged = false;
}

void ConnectionStream::begin_body() {
  if (phase_ != Phase::headers) return;
  phase_ = Phase::body;
  body_start_ = Clock::now();
}

void ConnectionStream::end_body() { phase_ = Phase::handler; }

// ---------------------------------------------------------------------------------------------
// ConnectionQueue

ConnectionQueue::ConnectionQueue(int threads, std::atomic<int>& active, std::function<void(std::function<void()>)> refuse)
    : refuse_(std::move(refuse)), active_(active), capacity_(threads) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { work(); });
}

void ConnectionQueue::enqueue(std::function<void()> fn) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (active_.load() < capacity_) {
      ++active_;
      jobs_.push_back(std::move(fn));
      cond_.notify_one();
      return;
    }
  }
  refuse_(std::move(fn));
}

void ConnectionQueue::work() {
  for (;;) {
    std::function<void()> fn;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cond_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // stopping, nothing left
      fn = std::move(jobs_.front());
      jobs_.pop_front();
    }
    fn();
    --active_;
  }
}

void ConnectionQueue::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cond_.notify_all();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
}

// ---------------------------------------------------------------------------------------------
// GuardedServer

GuardedServer::GuardedServer(const ConnectionLimits& limits, ConnectionHooks hooks)
    : limits_(limits), hooks_(std::move(hooks)) {
  // cpp-httplib's own limits still apply inside our loop: its per-recv timeouts are unused
  // (ConnectionStream polls), its keep-alive header advertises ours.
  set_keep_alive_max_count(static_cast<size_t>(limits_.keep_alive_max));
  set_keep_alive_timeout(static_cast<time_t>(std::max(1.0, limits_.idle_seconds)));
  new_task_queue = [this] {
    return new ConnectionQueue(limits_.max_connections, open_, [this](std::function<void()> fn) {
      refusing_thread_ = std::this_thread::get_id();
      fn();  // lands in process_and_close_socket, which sees the refusing thread
      refusing_thread_ = std::thread::id();
    });
  };
}

GuardedServer::~GuardedServer() = default;

ConnectionStream* GuardedServer::current() {
  std::lock_guard<std::mutex> lock(streams_mutex_);
  auto it = streams_.find(std::this_thread::get_id());
  return it == streams_.end() ? nullptr : it->second;
}

void write_raw_response(int fd, int status, const std::string& json_body, const std::string& request_id,
                        double write_seconds) {
  std::string r = "HTTP/1.1 " + std::to_string(status) + " " + reason_phrase(status) + "\r\n";
  r += "Content-Type: application/json\r\nConnection: close\r\n";
  if (!request_id.empty()) r += "X-Request-Id: " + request_id + "\r\n";
  r += "Content-Length: " + std::to_string(json_body.size()) + "\r\n\r\n" + json_body;
  const Clock::time_point deadline = Clock::now() + seconds(write_seconds);
  size_t off = 0;
  while (off < r.size()) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, ms_until(deadline)) <= 0) return;
    const ssize_t n = ::send(fd, r.data() + off, r.size() - off, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    off += static_cast<size_t>(n);
  }
}

void GuardedServer::refuse(int fd) {
  // On the listener's thread: never wait on this client.
  std::string ip;
  int port = 0;
  socket_address(fd, ::getpeername, ip, port);
  std::pair<std::string, std::string> answer{"{\"error\": \"too many open connections\", \"status\": \"busy\"}\n", ""};
  if (hooks_.refused) answer = hooks_.refused(ip);
  write_raw_response(fd, 503, answer.first, answer.second, 0.0);
  ::shutdown(fd, SHUT_WR);
  char sink[4096];
  while (::recv(fd, sink, sizeof sink, MSG_DONTWAIT) > 0) {
  }
  ::close(fd);
}

void GuardedServer::linger_close(int fd) {
  // The client may still be sending the body we refused: read it away for a while so that it
  // sees our answer instead of a connection reset (the kernel resets a socket closed with
  // unread data).
  ::shutdown(fd, SHUT_WR);
  const Clock::time_point deadline = Clock::now() + seconds(limits_.linger_seconds);
  uint64_t total = 0;
  char sink[16384];
  while (total < kLingerMaxBytes) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, ms_until(deadline)) <= 0) break;
    const ssize_t n = ::recv(fd, sink, sizeof sink, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    total += static_cast<uint64_t>(n);
  }
  ::close(fd);
}

bool GuardedServer::process_and_close_socket(socket_t sock) {
  if (refusing_thread_.load() == std::this_thread::get_id()) {
    refuse(sock);
    return false;
  }
  ConnectionStream strm(sock, limits_, draining_);
  {
    std::lock_guard<std::mutex> lock(streams_mutex_);
    streams_[std::this_thread::get_id()] = &strm;
  }
  bool ok = true, linger = false;
  for (int served = 0; served < limits_.keep_alive_max; ++served) {
    if (!strm.wait_request(served == 0 ? limits_.header_seconds : limits_.idle_seconds)) break;
    strm.begin_request();
    const bool last = served + 1 >= limits_.keep_alive_max || draining_;
    bool client_closes = false;
    ok = process_request(strm, last, client_closes, [&](httplib::Request& req) {
      if (hooks_.request_id) strm.request_id = hooks_.request_id(req);
    });
    if (strm.timed_out() && strm.request_bytes_out() == 0) {
      // The deadline passed before the headers were complete: cpp-httplib gives up silently.
      if (hooks_.timed_out_unanswered) hooks_.timed_out_unanswered(strm);
      break;
    }
    if (strm.close_after_response) linger = true;
    if (!ok || client_closes || last || strm.close_after_response || strm.timed_out()) break;
  }
  {
    std::lock_guard<std::mutex> lock(streams_mutex_);
    streams_.erase(std::this_thread::get_id());
  }
  if (linger) {
    linger_close(sock);
  } else {
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
  }
  return ok;
}

}  // namespace m2d_server
