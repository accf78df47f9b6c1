// Fast row-wise softmax (max-subtracted, sums in double), the twins of softmax_f32_ref
// (kernels/eltwise/eltwise.h): exp by vexp_avx512.h / vexp_avx2.h (~1 ulp), so the result
// agrees with the reference to a few ulps, not bit for bit.
#pragma once

#include <cstdint>

#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"

namespace m2d {

// src, dst [rows][cols], cols >= 1; dst may alias src. Thread t takes a contiguous share of rows.
void softmax_f32_avx512(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t);
void softmax_f32_avx2(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t);
void softmax_f32_rows_ref(int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t);
// The engine for isa (which must be cpu_supports()).
void softmax_f32(Isa isa, int64_t rows, int64_t cols, const float* src, float* dst, const ThreadSplit& t = {});

}  // namespace m2d
