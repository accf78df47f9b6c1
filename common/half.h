// IEEE fp16 <-> fp32, scalar: round to nearest even, NaN stays NaN (its top payload bits kept),
// fp16 overflow becomes infinity, fp16 subnormals are kept. One definition for the weight file
// (nets/) and the NPY reader and writer (common/npy). bf16: round to nearest even, a NaN stays a
// quiet NaN.
#pragma once

#include <cstdint>

namespace m2d {

uint16_t f32_to_f16(float x);
float f16_to_f32(uint16_t h);
uint16_t f32_to_bf16(float x);
float bf16_to_f32(uint16_t h);

}  // namespace m2d
