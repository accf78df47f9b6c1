// Backend names, and how a build without oneDNN answers a request for it (every build runs this).
#include <doctest/doctest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "common/error.h"
#include "nets/exec.h"
#include "nets/model.h"
#include "nets/onednn_layers.h"

using namespace m2d;

namespace {

// Runs a tool with stderr captured; returns (exit status, stderr).
std::pair<int, std::string> run_tool(const std::string& args) {
  const std::string err = "test_backend_option.stderr";
  const std::string cmd = std::string(M2D_BIN_DIR) + "/" + args + " >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  std::ifstream in(err);
  std::stringstream s;
  s << in.rdbuf();
  std::remove(err.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, s.str()};
}

}  // namespace

TEST_SUITE("onednn") {
TEST_CASE("backend names round-trip; unknown names are rejected") {
  CHECK(parse_backend("fast") == Backend::fast);
  CHECK(parse_backend("reference") == Backend::reference);
  CHECK(std::string(backend_name(Backend::onednn)) == "onednn");
  try {
    parse_backend("mkl");
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.status() == Status::bad_argument);
    CHECK(std::string(e.what()).find("'mkl'") != std::string::npos);
  }
}

TEST_CASE("--backend onednn: accepted with oneDNN, a clear error without") {
  const ModelConfig cfg = small_model_config(16);
  const TensorReader read = [](const std::string&, const std::vector<int64_t>& shape) {
    int64_t count = 1;
    for (int64_t d : shape) count *= d;
    return std::vector<float>(size_t(count), 0.5f);
  };
  const Model model(cfg.arch, read);
  const std::vector<float> x(size_t(cfg.arch.input_frames) * cfg.arch.input_bands, 0.25f);
  RunOptions opt;
  opt.backend = Backend::onednn;
  Outputs out;
  if (onednn_compiled()) {
    CHECK(parse_backend("onednn") == Backend::onednn);
    CHECK(model.onednn_engine() != nullptr);
    model.run(x.data(), 1, out, opt);
    CHECK(out.u.shape == std::vector<int64_t>{1, cfg.arch.embed_dim});
    return;
  }
  CHECK(model.onednn_engine() == nullptr);
  for (int way = 0; way < 2; ++way) {
    try {
      if (way == 0) parse_backend("onednn");
      else model.run(x.data(), 1, out, opt);
      FAIL("no error");
    } catch (const Error& e) {
      CHECK(e.status() == Status::unsupported);
      CHECK(std::string(e.what()).find("-DM2D_WITH_ONEDNN=ON") != std::string::npos);
    }
  }
  // The tools say so before any work (exit code of Status::unsupported, docs/errors.md).
  for (const char* tool : {"m2d-infer --backend onednn --model none.m2dw --input-tensor none.npy --output-dir none",
                           "m2d-bench --backend onednn --filter nothing"}) {
    CAPTURE(tool);
    const auto [rc, err] = run_tool(tool);
    CHECK(rc == exit_code(Status::unsupported));
    CHECK(err.find("this build has no oneDNN") != std::string::npos);
  }
}
}
