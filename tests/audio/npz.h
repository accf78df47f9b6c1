// Reads numpy .npz archives (zip, stored or deflated, zip64 sizes as numpy's savez writes
// them) into named NpyArrays, for the corpus fixtures. Test-only; zlib does the inflating.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "common/npy.h"

namespace m2d_test {

// Throws m2d::Error naming the file when it is not a readable zip of .npy members. With `only`
// non-empty, just those members (names without .npy) are inflated and parsed.
std::map<std::string, m2d::NpyArray> npz_read(const std::string& path, const std::vector<std::string>& only = {});

}  // namespace m2d_test
