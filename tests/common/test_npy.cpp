#include <doctest/doctest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/npy.h"

TEST_SUITE("common") {
TEST_CASE("npy: float32 round trip keeps shape and values") {
  std::vector<float> v = {1.5f, -2.f, 3.25f, 0.f, 7.f, 8.f};
  std::string img = m2d::npy_serialize_f32(v.data(), {2, 3});
  CHECK(img.size() % 64 == (v.size() * 4) % 64);  // header padded to 64 bytes
  auto a = m2d::npy_parse("mem", reinterpret_cast<const uint8_t*>(img.data()), img.size());
  CHECK(a.shape == std::vector<int64_t>{2, 3});
  CHECK(a.to_float() == v);
}

TEST_CASE("npy: every truncation of a valid image is a clear bad_file error") {
  std::vector<float> v(12, 1.f);
  std::string img = m2d::npy_serialize_f32(v.data(), {3, 4});
  for (size_t cut = 0; cut < img.size(); ++cut) {
    CAPTURE(cut);
    try {
      m2d::npy_parse("cut.npy", reinterpret_cast<const uint8_t*>(img.data()), cut);
      FAIL("accepted a truncated file");
    } catch (const m2d::Error& e) {
      CHECK(e.status() == m2d::Status::bad_file);
      CHECK(std::string(e.what()).find("cut.npy") == 0);
    }
  }
}

TEST_CASE("npy: unsupported dtypes and Fortran order are refused by name") {
  std::vector<float> v(4, 1.f);
  std::string img = m2d::npy_serialize_f32(v.data(), {4});
  std::string big_endian = img;
  big_endian.replace(big_endian.find("<f4"), 3, ">f4");
  CHECK_THROWS_WITH_AS(m2d::npy_parse("x.npy", reinterpret_cast<const uint8_t*>(big_endian.data()), big_endian.size()),
                       doctest::Contains("'>f4'"), m2d::Error);
  std::string fortran = img;
  fortran.replace(fortran.find("False"), 5, "True ");
  CHECK_THROWS_WITH_AS(m2d::npy_parse("x.npy", reinterpret_cast<const uint8_t*>(fortran.data()), fortran.size()),
                       doctest::Contains("Fortran"), m2d::Error);
}
}
