// m2d::Error: the one exception type inside the engine. It carries a Status (which becomes the
// C API's status and a tool's exit code) and a message that names the object, the value, the
// rule and, where there is one, the way out:
//   "model.m2dw: tensor 'encoder.conv1.weight': shape [64,3,7,7], expected [64,1,7,7]"
// Nothing a file, an option or a caller passes may reach an assert: validate and throw this.
#pragma once

#include <stdexcept>
#include <string>

namespace m2d {

enum class Status : int {
  ok = 0,
  bad_argument = 1,   // an option, parameter or call out of its documented range
  bad_file = 2,       // a file that exists but is not what it claims (corrupt, truncated, wrong kind)
  io_error = 3,       // cannot open, read, write or rename (missing file, full disk, permissions)
  unsupported = 4,    // valid but not handled by this build (a newer file version, a codec)
  out_of_memory = 5,
  internal = 6,       // a bug in m2d
};

// Process exit codes of the m2d-* tools, documented in docs/errors.md. 0 is success, 1 is
// "some inputs of a batch failed" (the rest were written).
inline int exit_code(Status s) {
  switch (s) {
    case Status::ok: return 0;
    case Status::bad_argument: return 2;
    case Status::bad_file: return 3;
    case Status::io_error: return 4;
    case Status::unsupported: return 5;
    case Status::out_of_memory: return 6;
    case Status::internal: return 70;
  }
  return 70;
}

inline const char* status_name(Status s) {
  switch (s) {
    case Status::ok: return "ok";
    case Status::bad_argument: return "bad argument";
    case Status::bad_file: return "bad file";
    case Status::io_error: return "i/o error";
    case Status::unsupported: return "unsupported";
    case Status::out_of_memory: return "out of memory";
    case Status::internal: return "internal error";
  }
  return "internal error";
}

class Error : public std::runtime_error {
 public:
  Error(Status status, const std::string& message) : std::runtime_error(message), status_(status) {}
  Status status() const { return status_; }

 private:
  Status status_;
};

}  // namespace m2d
