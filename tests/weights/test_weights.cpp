#include <doctest/doctest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>

#include "common/error.h"
#include "nets/weight_file.h"
#include "tests/weights/weights_fixture.h"

using namespace m2d;
using namespace m2d_test;

TEST_SUITE("weights") {
TEST_CASE("parameter counts of the paper configuration equal SPEC §2") {
  const ModelConfig paper;
  CHECK(paper.arch.num_classes == 1101);
  CHECK(parameter_count(paper, "encoder") == 24550848);
  CHECK(parameter_count(paper, "decoder_mel") == 12169857);
  CHECK(parameter_count(paper, "decoder_melody") == 873473);
  CHECK(parameter_count(paper, "decoder_rhythm") == 873473);
  CHECK(parameter_count(paper, "predictor") == 4037757);
  CHECK_THROWS_AS(parameter_count(paper, "decoder"), Error);
  ModelConfig deploy = paper;
  deploy.arch.has_decoder_mel = deploy.arch.has_decoder_melody = deploy.arch.has_decoder_rhythm = false;
  CHECK(parameter_count(deploy, "decoder_mel") == 0);
  CHECK(parameter_count(deploy, "encoder") == 24550848);
}

TEST_CASE("expected tensors: canonical names, BN quadruples, decoders only when present") {
  const ModelConfig c = small_model_config(16);
  const std::vector<TensorSpec> t = expected_tensors(c);
  REQUIRE(!t.empty());
  CHECK(t.front().name == "encoder.conv1.weight");
  CHECK(t.front().shape == std::vector<int64_t>{8, 1, 7, 7});
  CHECK(t.back().name == "predictor.output.bias");
  auto find = [&](const std::string& n) -> const TensorSpec* {
    for (const TensorSpec& s : t) {
      if (s.name == n) return &s;
    }
    return nullptr;
  };
  REQUIRE(find("encoder.stages.2.0.downsample.0.weight"));
  CHECK(find("encoder.stages.2.0.downsample.0.weight")->shape == std::vector<int64_t>{128, 64, 1, 1});
  REQUIRE(find("encoder.stages.3.0.bn3.running_var"));
  CHECK(find("encoder.stages.3.0.bn3.running_var")->shape == std::vector<int64_t>{256});
  CHECK(find("encoder.conv6.weight")->shape == std::vector<int64_t>{64, 256, 1, 1});
  CHECK(find("decoder_mel.deconvs.7.weight")->shape == std::vector<int64_t>{8, 1, 4, 4});
  CHECK(find("decoder_mel.deconvs.6.bias") == nullptr);
  CHECK(find("decoder_rhythm.out.weight")->shape == std::vector<int64_t>{1, 4, 1});
  CHECK(find("predictor.blocks.2.se_up.weight")->shape == std::vector<int64_t>{64, 8});
  CHECK(find("predictor.output.weight")->shape == std::vector<int64_t>{16, 64});
  ModelConfig d = c;
  d.arch.has_decoder_mel = false;
  for (const TensorSpec& s : expected_tensors(d)) CHECK(s.name.rfind("decoder_mel.", 0) == std::string::npos);
}

TEST_CASE("round trip: every tensor, the metadata, extra keys and the transition matrix come back") {
  const std::string dir = temp_dir("roundtrip");
  ModelConfig c = small_model_config(5);
  c.model_id = "round-trip";
  c.frontend.fmin = 30.f;
  c.frontend.top_db = 0.f;
  c.frontend.db_ref = "one";
  c.input.norm_offset = -50.f;
  c.arch.resatt_shortcut = false;
  for (int i = 0; i < 5; ++i) {
    c.dance_ids.push_back("id" + std::to_string(i));
    c.dance_names.push_back("name with spaces " + std::to_string(i));
    c.dance_beats.push_back(4 + i);
  }
  WeightWriter w(c);
  add_random_tensors(w, 11);
  const std::vector<float> m = random_transition(5, 2);
  w.add("transition", {5, 5}, m.data());
  MetaEntry extra{"vendor.note", {}};
  extra.value.type = MetaType::string;
  extra.value.strings = {"kept"};
  w.add_metadata(extra);
  CHECK_THROWS_AS(w.add_metadata(MetaEntry{"m2d.arch.embed_dim", {MetaType::i64, MetaType::i64, {3}, {}, {}}}), Error);
  const std::string path = dir + "/model.m2dw";
  w.write(path);

  for (WeightFile::LoadMode mode : {WeightFile::LoadMode::map, WeightFile::LoadMode::copy}) {
    auto f = WeightFile::open(path, mode);
    CHECK(f->version() == 1);
    CHECK(f->file_bytes() == std::filesystem::file_size(path));
    const ModelConfig& r = f->config();
    CHECK(r.arch.base_width == 8);
    CHECK(r.arch.blocks == std::array<int, 4>{1, 1, 1, 1});
    CHECK(r.arch.num_classes == 5);
    CHECK_FALSE(r.arch.resatt_shortcut);
    CHECK(r.model_id == "round-trip");
    CHECK(r.frontend.fmin == 30.f);
    CHECK(r.frontend.top_db == 0.f);
    CHECK(r.frontend.db_ref == "one");
    CHECK(r.input.norm_offset == -50.f);
    CHECK(r.dance_ids == c.dance_ids);
    CHECK(r.dance_names == c.dance_names);
    CHECK(r.dance_beats == c.dance_beats);
    REQUIRE(f->extra_metadata().size() == 1);
    CHECK(f->extra_metadata()[0].key == "vendor.note");
    CHECK(f->extra_metadata()[0].value.strings[0] == "kept");
    CHECK(f->has_transition());
    CHECK(f->read_f32("transition") == m);
    CHECK(f->tensors().size() == expected_tensors(c).size() + 1);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    for (const TensorSpec& t : expected_tensors(c)) {
      const TensorInfo* info = f->find(t.name);
      REQUIRE(info);
      CHECK(info->shape == t.shape);
      CHECK(info->offset % 64 == 0);
      const float* view = f->f32_view(t.name);
      CHECK(reinterpret_cast<uintptr_t>(view) % 64 == 0);
      const std::vector<float> v = f->read_f32(t.name);
      CHECK(std::memcmp(view, v.data(), v.size() * 4) == 0);
      const bool var = t.name.size() > 12 && t.name.compare(t.name.size() - 12, 12, ".running_var") == 0;
      bool same = true;
      for (float x : v) same &= x == (var ? 1.f + 0.5f * u(rng) : u(rng));
      CHECK_MESSAGE(same, t.name);
    }
    CHECK_THROWS_WITH_AS(f->read_f32("nope"), doctest::Contains("model.m2dw: no tensor 'nope'"), Error);
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE("fp16 and bf16: round to nearest even, error bounds, special values") {
  // every fp16 value survives f16 -> f32 -> f16
  for (uint32_t h = 0; h < 65536; ++h) {
    const float x = f16_to_f32(uint16_t(h));
    if (std::isnan(x)) {
      CHECK(std::isnan(f16_to_f32(f32_to_f16(x))));
      continue;
    }
    REQUIRE(f32_to_f16(x) == h);
  }
  // midpoints between neighbours go to the even one, anything past them to the nearer one
  for (uint32_t h = 0; h < 0x7bff; ++h) {
    const float lo = f16_to_f32(uint16_t(h)), hi = f16_to_f32(uint16_t(h + 1));
    const float mid = 0.5f * (lo + hi);
    REQUIRE(f32_to_f16(mid) == ((h & 1) ? h + 1 : h));
    REQUIRE(f32_to_f16(std::nextafter(mid, hi)) == h + 1);
    REQUIRE(f32_to_f16(std::nextafter(mid, lo)) == h);
    REQUIRE(f32_to_f16(-mid) == (((h & 1) ? h + 1 : h) | 0x8000u));
  }
  CHECK(f32_to_f16(65504.f) == 0x7bff);
  CHECK(f32_to_f16(65519.f) == 0x7bff);
  CHECK(f32_to_f16(65520.f) == 0x7c00);
  CHECK(f32_to_f16(1e30f) == 0x7c00);
  CHECK(f32_to_f16(-std::numeric_limits<float>::infinity()) == 0xfc00);
  CHECK(std::isnan(f16_to_f32(f32_to_f16(std::numeric_limits<float>::quiet_NaN()))));
  CHECK(f32_to_f16(-0.f) == 0x8000);
  CHECK(f32_to_f16(1e-9f) == 0);
  // relative error of a normal-range value <= 2^-11 (fp16), 2^-8 (bf16)
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> mant(1.f, 2.f);
  std::uniform_int_distribution<int> expo(-14, 15);
  for (int i = 0; i < 100000; ++i) {
    const float x = std::ldexp(mant(rng), expo(rng)) * (i % 2 ? -1.f : 1.f);
    const float h = f16_to_f32(f32_to_f16(x)), b = bf16_to_f32(f32_to_bf16(x));
    if (std::fabs(x) < 65504.f) REQUIRE(std::fabs(h - x) <= std::ldexp(std::fabs(x), -11));
    REQUIRE(std::fabs(b - x) <= std::ldexp(std::fabs(x), -8));
  }
  CHECK(f32_to_bf16(1.f) == 0x3f80);
  CHECK(f32_to_bf16(1.f + std::ldexp(1.f, -8)) == 0x3f80);      // midpoint: to even
  CHECK(f32_to_bf16(1.f + 3 * std::ldexp(1.f, -8)) == 0x3f82);  // midpoint: to even
  CHECK(std::isnan(bf16_to_f32(f32_to_bf16(std::numeric_limits<float>::quiet_NaN()))));
}

TEST_CASE("fp16 storage: the file holds half the bytes and reads back within the bound") {
  const std::string dir = temp_dir("fp16");
  const ModelConfig c = small_model_config(4);
  WeightWriter w32(c), w16(c);
  add_random_tensors(w32, 1);
  add_random_tensors(w16, 1, DType::f16);
  w32.write(dir + "/f32.m2dw");
  w16.write(dir + "/f16.m2dw");
  auto a = WeightFile::open(dir + "/f32.m2dw"), b = WeightFile::open(dir + "/f16.m2dw");
  CHECK(b->file_bytes() < a->file_bytes() * 6 / 10);
  double worst = 0;
  for (const TensorInfo& t : a->tensors()) {
    CHECK(b->find(t.name)->dtype == DType::f16);
    const std::vector<float> x = a->read_f32(t.name), y = b->read_f32(t.name);
    for (size_t i = 0; i < x.size(); ++i) {
      // |x| <= 1.5: the fp16 spacing near x is at most 2^-10 |x|, and 2^-24 below 2^-14
      const double bound = std::max(std::ldexp(double(std::fabs(x[i])), -11), std::ldexp(1.0, -25));
      worst = std::max(worst, std::fabs(double(x[i]) - y[i]) / bound);
    }
  }
  CHECK(worst <= 1.0);
  CHECK_THROWS_WITH_AS(b->f32_view("encoder.conv1.weight"), doctest::Contains("f16"), Error);
  std::filesystem::remove_all(dir);
}

TEST_CASE("the writer refuses a missing, misshapen or unknown tensor by name") {
  const std::string dir = temp_dir("writer");
  const ModelConfig c = small_model_config(4);
  {
    WeightWriter w(c);
    add_random_tensors(w, 1);
    std::vector<float> z(8 * 3 * 49);
    w.add("encoder.conv1.weight", {8, 3, 7, 7}, z.data());
    CHECK_THROWS_WITH_AS(w.write(dir + "/x.m2dw"),
                         doctest::Contains("tensor 'encoder.conv1.weight': shape [8,3,7,7], expected [8,1,7,7] from m2d.arch.*"),
                         Error);
  }
  {
    ModelConfig partial = c;
    WeightWriter w(partial);
    for (const TensorSpec& t : expected_tensors(c)) {
      if (t.name == "predictor.blocks.1.bn2.running_mean") continue;
      std::vector<float> z(size_t(t.shape[0]) * (t.shape.size() > 1 ? t.shape[1] : 1) * 64);
      w.add(t.name, t.shape, z.data());
    }
    CHECK_THROWS_WITH_AS(w.write(dir + "/x.m2dw"), doctest::Contains("'predictor.blocks.1.bn2.running_mean' is missing"), Error);
  }
  {
    WeightWriter w(c);
    add_random_tensors(w, 1);
    float one = 1;
    w.add("encoder.fc.weight", {1}, &one);
    CHECK_THROWS_WITH_AS(w.write(dir + "/x.m2dw"), doctest::Contains("'encoder.fc.weight' is not a tensor"), Error);
  }
  {
    WeightWriter w(c);
    add_random_tensors(w, 1);
    std::vector<float> m = random_transition(4, 1);
    m[5] += 0.01f;
    w.add("transition", {4, 4}, m.data());
    CHECK_THROWS_WITH_AS(w.write(dir + "/x.m2dw"), doctest::Contains("row 1 sums to"), Error);
  }
  {
    ModelConfig bad = c;
    bad.dance_ids = {"a", "b"};
    WeightWriter w(bad);
    add_random_tensors(w, 1);
    CHECK_THROWS_WITH_AS(w.write(dir + "/x.m2dw"), doctest::Contains("m2d.model.dance_ids = (2 entries) should have"), Error);
  }
  CHECK_FALSE(std::filesystem::exists(dir + "/x.m2dw"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("the reader refuses a misshapen or missing tensor by name, entry and offset") {
  const std::string dir = temp_dir("reader");
  const std::string good = write_small(dir + "/good.m2dw");
  const std::string bytes = read_bytes(good);
  {
    std::string b = bytes;
    const size_t at = directory_entry(b, "encoder.stages.1.0.conv2.weight");
    REQUIRE(at != std::string::npos);
    const size_t dims = at + 8 + std::strlen("encoder.stages.1.0.conv2.weight") + 8;
    CHECK(get_at<int64_t>(b, dims + 16) == 3);
    put_at<int64_t>(b, dims + 16, 1);  // [16,16,3,3] -> [16,16,1,3]
    reseal(b);
    write_bytes(dir + "/shape.m2dw", b);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/shape.m2dw"),
                         doctest::Contains("shape.m2dw: tensor 'encoder.stages.1.0.conv2.weight' (entry "), Error);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/shape.m2dw"),
                         doctest::Contains("shape [16,16,1,3], expected [16,16,3,3] from m2d.arch.*"), Error);
  }
  {
    std::string b = bytes;
    const size_t at = directory_entry(b, "predictor.output.bias");
    REQUIRE(at != std::string::npos);
    b[at + 8 + 10] = 'X';  // predictor.Xutput.bias: unknown, and predictor.output.bias missing
    reseal(b);
    write_bytes(dir + "/name.m2dw", b);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/name.m2dw"), doctest::Contains("'predictor.Xutput.bias' (entry"), Error);
  }
  {
    std::string b = bytes;
    put_at<uint32_t>(b, 4, 3);
    write_bytes(dir + "/newer.m2dw", b);
    try {
      WeightFile::open(dir + "/newer.m2dw");
      FAIL("opened a version 3 file");
    } catch (const Error& e) {
      CHECK(e.status() == Status::unsupported);
      CHECK(std::string(e.what()).find("version 3 is newer than this build reads (<= 2)") != std::string::npos);
    }
  }
  {
    std::string b = bytes;
    b[b.size() - 100] ^= 0x10;
    write_bytes(dir + "/flip.m2dw", b);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/flip.m2dw"), doctest::Contains("flip.m2dw: checksum mismatch"), Error);
    // The checksum verified later: the file opens, verify() reports the same mismatch.
    auto late = WeightFile::open_unverified(dir + "/flip.m2dw");
    CHECK_THROWS_WITH_AS(late->verify(), doctest::Contains("flip.m2dw: checksum mismatch"), Error);
  }
  {
    // A damaged directory entry, not re-sealed: the damage is reported as such (the checksum)
    // whether the checksum is verified first or later.
    std::string b = bytes;
    const size_t at = directory_entry(b, "predictor.output.bias");
    REQUIRE(at != std::string::npos);
    b[at + 8 + 10] = 'X';
    write_bytes(dir + "/unsealed.m2dw", b);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/unsealed.m2dw"), doctest::Contains("unsealed.m2dw: checksum mismatch"), Error);
    CHECK_THROWS_WITH_AS(WeightFile::open_unverified(dir + "/unsealed.m2dw"),
                         doctest::Contains("unsealed.m2dw: checksum mismatch"), Error);
  }
  {
    // A good file: the same checksum and tensors either way, and verify() passes.
    auto now = WeightFile::open(good);
    auto late = WeightFile::open_unverified(good);
    CHECK_NOTHROW(late->verify());
    CHECK(late->checksum() == now->checksum());
    REQUIRE(late->tensors().size() == now->tensors().size());
    CHECK(late->read_f32("predictor.output.bias") == now->read_f32("predictor.output.bias"));
  }
  {
    // a transition value changed and the file re-sealed: the row-sum rule catches it
    auto f = WeightFile::open(good);
    std::string b = bytes;
    const uint64_t data_offset = get_at<uint64_t>(b, 32);
    put_at<float>(b, size_t(data_offset + f->find("transition")->offset), 0.9f);
    reseal(b);
    write_bytes(dir + "/rows.m2dw", b);
    CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/rows.m2dw"), doctest::Contains("tensor 'transition': row 0 sums to"), Error);
  }
  CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/absent.m2dw"), doctest::Contains("absent.m2dw: cannot open"), Error);
  CHECK_THROWS_WITH_AS(WeightFile::open(dir), doctest::Contains("not a regular file"), Error);
  REQUIRE(::mkfifo((dir + "/fifo.m2dw").c_str(), 0600) == 0);
  CHECK_THROWS_WITH_AS(WeightFile::open(dir + "/fifo.m2dw"), doctest::Contains("fifo.m2dw: not a regular file"), Error);
  std::filesystem::remove_all(dir);
}

TEST_CASE("copy mode: the file may be truncated or removed once open") {
  const std::string dir = temp_dir("copy");
  const std::string path = write_small(dir + "/m.m2dw");
  auto f = WeightFile::open(path, WeightFile::LoadMode::copy);
  const std::vector<float> before = f->read_f32("predictor.output.weight");
  std::filesystem::resize_file(path, 100);
  std::filesystem::remove(path);
  CHECK(f->read_f32("predictor.output.weight") == before);
  CHECK(f->f32_view("predictor.output.weight")[0] == before[0]);
  std::filesystem::remove_all(dir);
}
}

TEST_SUITE("weights") {
TEST_CASE("map mode: a file replaced by rename keeps serving the old weights") {
  const std::string dir = temp_dir("rename");
  const std::string path = write_small(dir + "/m.m2dw");
  auto old_file = WeightFile::open(path);  // LoadMode::map
  const std::vector<float> before = old_file->read_f32("predictor.output.weight");
  ModelConfig c = small_model_config(4);
  WeightWriter w(c);
  add_random_tensors(w, 99);
  w.write(path);  // AtomicFile: temporary, fsync, rename over the mapped file
  CHECK(WeightFile::open(path)->read_f32("predictor.output.weight") != before);
  CHECK(old_file->read_f32("predictor.output.weight") == before);
  CHECK(old_file->config().dance_ids.size() == 4);
  std::filesystem::remove_all(dir);
}
}
