// libFuzzer target: the dance-library loader (dance/library.h). The input is library.json; when
// it contains the line "--clip--", what follows is written as the clip file "fuzz.npy". The
// folder also holds a valid 13-joint clip "a.npy" (30 frames at 30 fps), so that mutated
// indexes which refer to it get past the clip checks. Anything but a loaded library or an
// m2d::Error(bad_file | io_error | unsupported) is a finding.
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "common/error.h"
#include "common/npy.h"
#include "dance/library.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& dir = m2d_fuzz::scratch_dir();
  static const bool have_clip = [&] {
    std::vector<float> pos(30 * 13 * 3, 0.25f);
    m2d::npy_write_f32(dir + "/a.npy", pos.data(), {30, 13, 3});
    return true;
  }();
  (void)have_clip;
  std::string index, clip;
  m2d_fuzz::split(data, size, "\n--clip--\n", index, clip);
  m2d_fuzz::write_bytes(dir + "/library.json", index.data(), index.size());
  m2d_fuzz::write_bytes(dir + "/fuzz.npy", clip.data(), clip.size());
  try {
    const m2d::DanceLibrary lib = m2d::DanceLibrary::load(dir);
    for (const m2d::DancePhrase& p : lib.phrases()) {
      if (p.beats < 1 || p.beat_times.size() != static_cast<size_t>(p.beats) + 1) std::abort();
      if (p.data.positions.size() != static_cast<size_t>(p.data.frames) * p.data.joints * 3) std::abort();
    }
  } catch (const m2d::Error& e) {
    const m2d::Status s = e.status();
    if (s != m2d::Status::bad_file && s != m2d::Status::io_error && s != m2d::Status::unsupported) std::abort();
  }
  return 0;
}
