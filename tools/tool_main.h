// What every m2d-* tool's main() shares: --version, and the one place where a parse error or
// an exception becomes a message on stderr and an exit code (docs/errors.md):
//   --help, --version            exit 0 (text on stdout)
//   a bad option                 CLI11's message, exit 2 (bad argument)
//   m2d::Error{status, message}  "m2d-<tool>: message", exit m2d::exit_code(status)
//   std::bad_alloc               "m2d-<tool>: out of memory", exit 6
//   any other std::exception     "m2d-<tool>: internal error: what", exit 70
// Header-only: the tools, m2d-bench and the examples include it; the library never does.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <new>
#include <string>

#include "common/error.h"
#include "common/version.h"
#include "dance/pipeline.h"

namespace m2d::tool {

// Adds --version: "m2d-<tool> 0.2.0" and the file formats the tool reads or writes.
inline void add_version_flag(CLI::App& app, const std::string& tool, std::initializer_list<FormatVersion> formats) {
  app.set_version_flag("--version", version_text(tool, version_string(), formats), "print the version and the file formats it uses, then exit");
}

// Parses argv into `app`, then runs `body` (returns the exit code), reporting every failure as
// the header says. `tool` is the name messages start with ("m2d-infer").
template <class Body>
int run_main(const char* tool, CLI::App& app, int argc, char** argv, Body&& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : exit_code(Status::bad_argument);
  }
  try {
    return body();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: %s\n", tool, e.what());
    return exit_code(e.status());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: out of memory\n", tool);
    return exit_code(Status::out_of_memory);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", tool, e.what());
    return exit_code(Status::internal);
  }
}

// Builds under AddressSanitizer/LeakSanitizer check for leaks at exit: there, everything is freed.
#if defined(__SANITIZE_ADDRESS__)
#define M2D_LEAK_CHECKED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(leak_sanitizer)
#define M2D_LEAK_CHECKED 1
#endif
#endif

// Ends the process with `rc` now, outputs flushed, leaving `kept` (the loaded model) to the OS
// instead of freeing it; only for a tool's last step. Leak-checked builds free it and return rc.
inline int exit_leaving(int rc, std::shared_ptr<const void>& kept) {
#if defined(M2D_LEAK_CHECKED)
  kept.reset();
  return rc;
#else
  (void)kept;
  std::fflush(nullptr);
  std::_Exit(rc);
#endif
}

// Where the bundled demo.m2dw and demo_library/ are when --model/--library are absent
// (find_bundled_models from the executable's folder), else ./models. Looked up from the
// executable, not the working directory, so that `build/bin/m2d-infer song.ogg` works anywhere.
inline std::filesystem::path bundled_models_dir(const char* argv0) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) exe = fs::absolute(argv0, ec);
  const fs::path found = find_bundled_models(exe.parent_path());
  return found.empty() ? fs::path("models") : found;
}

}  // namespace m2d::tool
