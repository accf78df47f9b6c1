// int8 end to end on the small configuration with random weights: m2d-convert quantize's library
// call (nets/quantize.h) on random calibration phrases (with and without the range search), the quantised file (version 2, i8 weights
// with their scales) loaded for int8 against the fp32 source: u within int8's error, a phrase's
// result independent of the batch and the thread count (bit for bit), the reference backend on
// the dequantised weights, the errors for an unquantised file asked for int8 and for inconsistent
// int8 tensors, and a CPU without AVX-512 VNNI running fp32 (the test_gemm_int8_novnni entry runs
// this file again with M2D_CPU_DISABLE=avx512_vnni).
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "common/error.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "nets/model.h"
#include "nets/quantize.h"
#include "nets/weight_file.h"
#include "tests/kernels/kernel_test_util.h"
#include "tests/kernels/random_model.h"
#include "tests/weights/weights_fixture.h"

using namespace m2d;
using namespace m2d_test;

TEST_SUITE("kernels") {
TEST_CASE("int8 graph: quantise, load, close to fp32, independent of batch and threads") {
  const std::string dir = temp_dir("int8_graph");
  const std::string src = write_small_random_model(dir + "/fp32.m2dw"), dst = dir + "/int8.m2dw";
  auto fp32_file = WeightFile::open(src);
  const ArchConfig& arch = fp32_file->config().arch;
  const int64_t in = int64_t(arch.input_frames) * arch.input_bands;
  const int calib = 6, n = 3;
  const auto phrases = random_floats(size_t(calib * in), 77u, -1.f, 1.f);
  const auto layers = quantize_weight_file(src, dst, phrases.data(), calib, QuantizeOptions{});
  int int8_layers = 0;
  for (const QuantizedLayer& l : layers) {
    CAPTURE(l.name);
    if (l.name == "encoder.conv1") CHECK_FALSE(l.int8);  // the stem: one input channel
    else CHECK(l.cosine >= 0.99);
    int8_layers += l.int8;
  }
  CHECK(int8_layers >= int(layers.size()) - 3);
  // The range search keeps, per layer, the candidate of the highest output cosine; the
  // percentile asked for is one of them, so no layer does worse than with it alone.
  QuantizeOptions fixed;
  fixed.search_range = false;
  const auto fixed_layers = quantize_weight_file(src, dir + "/int8_fixed.m2dw", phrases.data(), calib, fixed);
  REQUIRE(fixed_layers.size() == layers.size());
  int searched_elsewhere = 0;
  for (size_t i = 0; i < layers.size(); ++i) {
    CAPTURE(layers[i].name);
    REQUIRE(fixed_layers[i].name == layers[i].name);
    if (layers[i].name == "encoder.conv1") continue;
    CHECK(fixed_layers[i].range == "p99.99");
    CHECK(layers[i].cosine >= fixed_layers[i].cosine);
    searched_elsewhere += layers[i].range != "p99.99";
  }
  MESSAGE(searched_elsewhere << " of " << layers.size() << " layers took another range than p99.99");
  auto q_file = WeightFile::open(dst);
  CHECK(q_file->has_int8());
  CHECK(q_file->version() == 2);
  CHECK(fp32_file->version() == 1);
  CHECK(q_file->file_bytes() < fp32_file->file_bytes() / 2);

  LoadOptions int8_load;
  int8_load.storage.precision = Precision::int8;
  const Model fp32(fp32_file), int8(q_file, int8_load);
  CHECK(int8.precision() == (precision_runs(Precision::int8) ? Precision::int8 : Precision::fp32));
  if (!precision_runs(Precision::int8)) MESSAGE("this CPU runs the int8 model in fp32: " << precision_fallback_message(Precision::int8));
  const auto x = random_floats(size_t(n * in), 123u, -1.f, 1.f);  // not the calibration phrases
  const int e = fp32.embed_dim(), k = fp32.num_classes();
  RunOptions opt;
  opt.mel = opt.melody = opt.rhythm = false;
  Outputs want, got3, got1, ref;
  fp32.run(x.data(), n, want, opt);
  int8.run(x.data(), n, got3, opt);
  double worst_u = 1;
  for (int i = 0; i < n; ++i) worst_u = std::min(worst_u, cosine(got3.u.data.data() + i * e, want.u.data.data() + i * e, size_t(e)));
  MESSAGE("int8 vs fp32: min cosine of u " << worst_u);
  CHECK(worst_u >= 0.995);
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    RunOptions o = opt;
    o.threads = threads;
    int8.run(x.data() + in, 1, got1, o);
    CHECK(std::memcmp(got1.u.data.data(), got3.u.data.data() + e, sizeof(float) * size_t(e)) == 0);
    CHECK(std::memcmp(got1.logits.data.data(), got3.logits.data.data() + k, sizeof(float) * size_t(k)) == 0);
  }
  // The reference backend reads the dequantised weights (i8 x scale) in fp32.
  RunOptions r = opt;
  r.backend = Backend::reference;
  int8.run(x.data(), n, ref, r);
  for (int i = 0; i < n; ++i) CHECK(cosine(ref.u.data.data() + i * e, want.u.data.data() + i * e, size_t(e)) >= 0.995);

  // Asked for int8, a file without int8 tensors says how to make one.
  CHECK_THROWS_WITH_AS(Model(fp32_file, int8_load), doctest::Contains("quantise it with m2d-convert quantize"), Error);
  CHECK_THROWS_WITH_AS(quantize_weight_file(dst, dir + "/again.m2dw", phrases.data(), calib, QuantizeOptions{}),
                       doctest::Contains("already quantised"), Error);
  std::vector<float> with_nan = phrases;
  with_nan[size_t(in + 7)] = std::nanf("");
  CHECK_THROWS_WITH_AS(quantize_weight_file(src, dir + "/nan.m2dw", with_nan.data(), calib, QuantizeOptions{}),
                       doctest::Contains("calibration phrase 1, element 7 is not finite"), Error);
}

TEST_CASE("int8 weight file: the writer and the reader refuse inconsistent int8 tensors") {
  const std::string dir = temp_dir("int8_file");
  const std::string src = write_small_random_model(dir + "/fp32.m2dw");
  auto f = WeightFile::open(src);
  const std::string name = "encoder.stages.0.0.conv1.weight";
  const TensorInfo* t = f->find(name);
  REQUIRE(t);
  const std::vector<float> v = f->read_f32(name);
  const int rows = int(t->shape[0]);
  std::vector<int8_t> w8(v.size());
  std::vector<float> scale(static_cast<size_t>(rows));
  int8_quantize_rows(rows, t->numel() / rows, v.data(), w8.data(), scale.data());
  const auto build = [&](auto&& change) {
    WeightWriter w(f->config());
    for (const TensorInfo& u : f->tensors())
      if (u.name != name) w.add(u.name, u.shape, f->read_f32(u.name).data());
    change(w);
    return w;
  };
  // Well formed: written as version 2, read back dequantised.
  build([&](WeightWriter& w) { w.add_int8(name, t->shape, w8.data(), scale, 0.01f, 0); }).write(dir + "/ok.m2dw");
  auto ok = WeightFile::open(dir + "/ok.m2dw");
  CHECK(ok->version() == 2);
  const std::vector<float> back = ok->read_f32(name);
  CHECK(back[5] == float(w8[5]) * scale[5 / size_t(t->numel() / rows)]);
  Int8Weight q;
  CHECK(ok->int8_weight(name, q));
  CHECK(q.input_scale == 0.01f);
  CHECK_FALSE(ok->int8_weight("encoder.conv1.weight", q));

  const auto refused = [&](auto&& change, const char* why) {
    CAPTURE(why);
    CHECK_THROWS_WITH_AS(build(change).write(dir + "/bad.m2dw"), doctest::Contains(why), Error);
  };
  refused([&](WeightWriter& w) { w.add_raw(name, t->shape, DType::i8, w8.data()); }, "without 'encoder.stages.0.0.conv1.weight_scale'");
  refused([&](WeightWriter& w) { w.add_int8(name, t->shape, w8.data(), scale, 0.01f, 7); }, "zero point 7.000000 is not 0 or 128");
  refused([&](WeightWriter& w) { w.add_int8(name, t->shape, w8.data(), scale, -1.f, 0); }, "input scale -1.000000 is not finite and > 0");
  refused([&](WeightWriter& w) {
    std::vector<float> s = scale;
    s[2] = 0.f;
    w.add_int8(name, t->shape, w8.data(), s, 0.01f, 0);
  }, "scale 2 = 0.000000 is not finite and > 0");
  refused([&](WeightWriter& w) {
    std::vector<int8_t> bad = w8;
    bad[3] = -128;
    w.add_int8(name, t->shape, bad.data(), scale, 0.01f, 0);
  }, "element 3 is -128");
  refused([&](WeightWriter& w) {
    w.add(name, t->shape, v.data());
    const float qz[2] = {0.01f, 0.f};
    w.add("encoder.stages.0.0.conv1.input_quant", {2}, qz);
  }, "is not stored as i8");

  // The reader: an i8 tensor in a file that says version 1, and a corrupted zero point.
  std::string bytes = read_bytes(dir + "/ok.m2dw");
  std::string old = bytes;
  put_at<uint32_t>(old, 4, 1);
  reseal(old);
  write_bytes(dir + "/v1.m2dw", old);
  CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/v1.m2dw"), doctest::Contains("dtype i8 in a version 1 file"), Error);
  // The input_quant tensor's two floats {0.01, 0}: the only such pair in the file's data.
  const float pair[2] = {0.01f, 0.f};
  const size_t at = bytes.find(std::string(reinterpret_cast<const char*>(pair), 8));
  REQUIRE(at != std::string::npos);
  put_at<float>(bytes, at + 4, 5.f);
  reseal(bytes);
  write_bytes(dir + "/zp.m2dw", bytes);
  CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/zp.m2dw"), doctest::Contains("zero point 5.000000 is not 0 or 128"), Error);
}
}
