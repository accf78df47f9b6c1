// The oneDNN backend, layer by layer, against the reference kernels (rel. error <= 1e-5): every
// encoder conv2d shape of the paper configuration (bench/shapes/encoder_conv2d.txt) with the
// fused bias / residual / ReLU epilogue, every ConvTranspose2d of D1, and the 1-D layers of D2/D3,
// at batch 1 and 2, on 1 and 2 threads. The layers run through their own run() with a oneDNN
// session in the context: the same dispatch line the graph uses.
#include <doctest/doctest.h>

#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "backends/onednn/onednn.h"
#include "common/error.h"
#include "nets/layers.h"
#include "nets/onednn_layers.h"
#include "tests/kernels/kernel_test_util.h"

using namespace m2d;
using namespace m2d_test;

namespace {

struct Row {
  std::string name;
  std::vector<int> v;
};

std::vector<Row> read_rows(const std::string& file, size_t columns) {
  const std::string path = std::string(M2D_SOURCE_DIR) + "/bench/shapes/" + file;
  std::ifstream in(path);
  REQUIRE_MESSAGE(in.good(), path);
  std::vector<Row> rows;
  std::string text;
  while (std::getline(in, text)) {
    if (text.empty() || text[0] == '#') continue;
    std::istringstream f(text);
    Row r;
    r.v.resize(columns);
    f >> r.name;
    for (int& x : r.v) f >> x;
    REQUIRE_MESSAGE(bool(f), path << ": " << text);
    rows.push_back(r);
  }
  return rows;
}

// A oneDNN session on a fresh engine, as Model::run opens one.
struct Dnnl {
  std::shared_ptr<onednn::Engine> engine = make_onednn_engine();
  ExecContext ctx;
  std::unique_ptr<OnednnRun> run;
  explicit Dnnl(int threads) {
    ctx.threads = threads;
    ctx.isa = best_isa();
    run = std::make_unique<OnednnRun>(engine.get(), ctx, nullptr, 0);
  }
};

}  // namespace

TEST_SUITE("onednn") {
TEST_CASE("conv2d: every encoder shape, bias / residual / ReLU, batch 1 and 2, 1 and 2 threads") {
  const std::vector<Row> rows = read_rows("encoder_conv2d.txt", 8);
  REQUIRE(rows.size() >= 20);
  uint32_t seed = 1;
  for (int threads : {2, 1}) {
    Dnnl d(threads);
    std::vector<Conv2dLayer> layers(rows.size());  // alive while the engine is (Session::conv)
    for (size_t i = 0; i < rows.size(); ++i) {
      const std::vector<int>& v = rows[i].v;
      Conv2dLayer& l = layers[i];
      l.name = rows[i].name;
      l.shape = Conv2dShape{0, v[0], v[1], v[2], v[3], v[4], v[4], v[5], v[6]};
      const int64_t k = int64_t(v[0]) * v[4] * v[4];
      l.weights = random_floats(size_t(v[3] * k), ++seed, -1.7f / std::sqrt(float(k)), 1.7f / std::sqrt(float(k)));
      // Alternate the epilogues: bias + residual + ReLU, bias only, residual + ReLU without bias.
      const int kind = int(i % 3);
      if (kind != 2) l.bias = random_floats(size_t(v[3]), ++seed);
      l.act = kind == 1 ? Activation::none : Activation::relu;
      for (int n : {1, 2}) {
        if (threads == 1 && n == 2) continue;  // one thread: batch 1 only (time)
        Conv2dShape s = l.shape;
        s.n = n;
        const auto src = random_floats(size_t(n) * v[0] * v[1] * v[2], ++seed);
        const size_t out = size_t(n) * l.out_floats();
        const auto res = kind == 1 ? std::vector<float>() : random_floats(out, ++seed);
        std::vector<float> want(out), got(out, -7.f);
        conv2d_f32_nchw_ref(s, {src.data(), l.weights.data(), l.bias.empty() ? nullptr : l.bias.data(),
                                res.empty() ? nullptr : res.data(), want.data(), l.act});
        l.run(n, src.data(), res.empty() ? nullptr : res.data(), got.data(), &d.ctx);
        CAPTURE(l.name);
        CAPTURE(n);
        CAPTURE(threads);
        CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
      }
    }
    if (threads == 2)
      for (const std::string& impl : d.engine->implementations()) MESSAGE(impl);
  }
}

TEST_CASE("conv_transpose2d: every D1 layer, batch 1 and 2") {
  const std::vector<Row> rows = read_rows("decoder_conv_transpose2d.txt", 7);
  REQUIRE(rows.size() == 8);
  Dnnl d(2);
  uint32_t seed = 100;
  std::vector<ConvTranspose2dLayer> layers(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    const std::vector<int>& v = r.v;
    ConvTranspose2dLayer& l = layers[i];
    l.name = r.name;
    l.shape = ConvTranspose2dShape{0, v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
    const float a = 1.7f / std::sqrt(float(v[0]) * v[4] * v[4] / (v[5] * v[5]));
    l.weights = random_floats(size_t(v[0]) * v[3] * v[4] * v[4], ++seed, -a, a);
    l.bias = random_floats(size_t(v[3]), ++seed);
    l.act = r.name == "D1.7" ? Activation::none : Activation::relu;
    for (int n : {1, 2}) {
      ConvTranspose2dShape s = l.shape;
      s.n = n;
      const auto src = random_floats(size_t(n) * v[0] * v[1] * v[2], ++seed);
      const size_t out = size_t(n) * l.out_floats();
      std::vector<float> want(out), got(out, -7.f);
      conv_transpose2d_f32_nchw_ref(s, {src.data(), l.weights.data(), l.bias.data(), want.data(), l.act});
      l.run(n, src.data(), got.data(), &d.ctx);
      CAPTURE(l.name);
      CAPTURE(n);
      CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
    }
  }
  for (const std::string& impl : d.engine->implementations()) MESSAGE(impl);
}

TEST_CASE("conv1d and conv_transpose1d (D2/D3 shapes, stride and padding tails)") {
  Dnnl d(2);
  uint32_t seed = 200;
  // D2/D3: ConvTranspose1d k2 s2 up to 128 wide, then a 1x1 Conv1d to one channel (sigmoid for D3).
  const ConvTranspose1dShape tshapes[] = {{0, 512, 8, 256, 2, 2, 0}, {0, 64, 64, 32, 2, 2, 0}, {0, 24, 13, 10, 5, 3, 2}};
  std::vector<ConvTranspose1dLayer> tlayers(std::size(tshapes));
  std::vector<Conv1dLayer> clayers(2);
  for (size_t i = 0; i < std::size(tshapes); ++i) {
    const ConvTranspose1dShape& shape = tshapes[i];
    ConvTranspose1dLayer& l = tlayers[i];
    l.name = "t1d." + std::to_string(shape.c_in);
    l.shape = shape;
    l.weights = random_floats(size_t(shape.c_in) * shape.c_out * shape.k, ++seed, -0.1f, 0.1f);
    l.bias = random_floats(size_t(shape.c_out), ++seed);
    l.act = Activation::relu;
    for (int n : {1, 3}) {
      ConvTranspose1dShape s = shape;
      s.n = n;
      const auto src = random_floats(size_t(n) * shape.c_in * shape.w, ++seed);
      const size_t out = size_t(n) * l.out_floats();
      std::vector<float> want(out), got(out, -7.f);
      conv_transpose1d_f32_ncw_ref(s, {src.data(), l.weights.data(), l.bias.data(), want.data(), l.act});
      l.run(n, src.data(), got.data(), &d.ctx);
      CAPTURE(l.name);
      CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
    }
  }
  const Conv1dShape cshapes[] = {{0, 32, 128, 1, 1, 1, 0}, {0, 16, 37, 9, 3, 2, 1}};
  for (size_t i = 0; i < 2; ++i) {
    const Conv1dShape& shape = cshapes[i];
    Conv1dLayer& l = clayers[i];
    l.name = "c1d." + std::to_string(shape.c_in);
    l.shape = shape;
    l.weights = random_floats(size_t(shape.c_out) * shape.c_in * shape.k, ++seed, -0.2f, 0.2f);
    l.bias = random_floats(size_t(shape.c_out), ++seed);
    l.act = Activation::sigmoid;
    for (int n : {1, 3}) {
      Conv1dShape s = shape;
      s.n = n;
      const auto src = random_floats(size_t(n) * shape.c_in * shape.w, ++seed);
      const size_t out = size_t(n) * l.out_floats();
      std::vector<float> want(out), got(out, -7.f);
      conv1d_f32_ncw_ref(s, {src.data(), l.weights.data(), l.bias.data(), want.data(), l.act});
      l.run(n, src.data(), got.data(), &d.ctx);
      CAPTURE(l.name);
      CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
    }
  }
}

TEST_CASE("the residual modes (separate pass, sum post-op, binary post-op) agree with the reference") {
  // Stage-0 and stage-3 bottleneck ends: 1x1 with bias, residual and ReLU; and a strided 3x3.
  const Conv2dShape shapes[] = {{0, 64, 16, 16, 256, 1, 1, 1, 0}, {0, 512, 4, 4, 2048, 1, 1, 1, 0}, {0, 32, 9, 9, 48, 3, 3, 2, 1}};
  uint32_t seed = 300;
  for (onednn::ResidualMode mode : {onednn::ResidualMode::separate, onednn::ResidualMode::sum, onednn::ResidualMode::binary}) {
    onednn::Engine engine(mode);
    ExecContext ctx;
    ctx.threads = 2;
    OnednnRun run(&engine, ctx, nullptr, 0);
    std::vector<Conv2dLayer> layers(std::size(shapes));
    for (size_t i = 0; i < std::size(shapes); ++i) {
      Conv2dLayer& l = layers[i];
      l.name = "res." + std::to_string(i);
      l.shape = shapes[i];
      const int64_t k = int64_t(l.shape.c_in) * l.shape.kh * l.shape.kw;
      l.weights = random_floats(size_t(l.shape.c_out * k), ++seed, -1.f / std::sqrt(float(k)), 1.f / std::sqrt(float(k)));
      l.bias = random_floats(size_t(l.shape.c_out), ++seed);
      l.act = Activation::relu;
      const int n = 2;
      Conv2dShape s = l.shape;
      s.n = n;
      const auto src = random_floats(size_t(n) * s.c_in * s.h * s.w, ++seed);
      const size_t out = size_t(n) * l.out_floats();
      const auto res = random_floats(out, ++seed);
      std::vector<float> want(out), got(out, -7.f);
      conv2d_f32_nchw_ref(s, {src.data(), l.weights.data(), l.bias.data(), res.data(), want.data(), l.act});
      l.run(n, src.data(), res.data(), got.data(), &ctx);
      CAPTURE(int(mode));
      CAPTURE(l.name);
      CHECK(max_rel_error(got.data(), want.data(), out) <= kKernelRelTolerance);
    }
  }
}

TEST_CASE("a layer the fp32 weights of which were dropped is refused by name") {
  Dnnl d(1);
  Conv2dLayer l;
  l.name = "encoder.stem";
  l.shape = Conv2dShape{0, 1, 8, 8, 4, 3, 3, 1, 1};
  std::vector<float> src(64, 1.f), dst(256);
  try {
    l.run(1, src.data(), nullptr, dst.data(), &d.ctx);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.status() == Status::unsupported);
    CHECK(std::string(e.what()).find("encoder.stem") != std::string::npos);
  }
}
}
