// libFuzzer target: the BVH reader (dance/bvh_read.h) on the input as a file's text. Anything
// but a clip whose skeleton validates and whose forward kinematics is finite, or an
// m2d::Error(bad_file | unsupported), is a finding.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "common/error.h"
#include "dance/bvh_read.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const m2d::BvhClip c = m2d::parse_bvh(text, "fuzz.bvh");
    c.skeleton.validate();
    if (c.motion.frames < 1) std::abort();
    for (float v : m2d::forward_kinematics(c.skeleton, c.motion))
      if (!std::isfinite(v)) std::abort();
  } catch (const m2d::Error& e) {
    if (e.status() != m2d::Status::bad_file && e.status() != m2d::Status::unsupported) std::abort();
  }
  return 0;
}
