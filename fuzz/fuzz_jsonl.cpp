// libFuzzer target: the phrase-embedding JSONL reader of m2d-coascent (train/phrase_jsonl.h),
// then what the trainer does next with the records (sequences by song, styles per class). The
// first input byte is a control byte: bit 0 labelled, bit 1 string dance ids "a","b","c" (else
// integer ids); K = 3. Anything but records or an m2d::Error(bad_file) is a finding.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/error.h"
#include "fuzz/fuzz_util.h"
#include "train/phrase_jsonl.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t control = data[0];
  const std::string path = m2d_fuzz::scratch_dir() + "/phrases.jsonl";
  m2d_fuzz::write_bytes(path, data + 1, size - 1);
  const bool labelled = control & 1;
  const std::vector<std::string> ids = (control & 2) ? std::vector<std::string>{"a", "b", "c"} : std::vector<std::string>{};
  constexpr int kClasses = 3;
  try {
    const auto records = m2d::train::read_phrase_jsonl(path, labelled, ids, kClasses);
    for (const auto& r : records) {
      if (r.u.empty() || r.u.size() != records.front().u.size()) std::abort();
      for (float v : r.u)
        if (!std::isfinite(v)) std::abort();
      if (labelled && (r.label < 0 || r.label >= kClasses)) std::abort();
    }
    (void)m2d::train::to_sequences(records, path);
    if (labelled) (void)m2d::train::class_styles(records, kClasses);
  } catch (const m2d::Error& e) {
    if (e.status() != m2d::Status::bad_file) std::abort();
  }
  return 0;
}
