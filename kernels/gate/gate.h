// Fast Res-Att gate (P): dst[i] = shortcut[i] + h[i] * gate[i] (or h[i] * gate[i] when shortcut
// is null): one FMA per element, so the twins agree with gate_f32_ref (kernels/eltwise/eltwise.h,
// multiply then add) to half an ulp of the product, and bit for bit without a shortcut. dst may
// alias shortcut or h.
#pragma once

#include <cstdint>

#include "kernels/cpu_features.h"
#include "kernels/thread_split.h"

namespace m2d {

// Thread t takes a contiguous share of the count elements.
void gate_f32_avx512(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                     const ThreadSplit& t);
void gate_f32_avx2(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                   const ThreadSplit& t);
void gate_f32_share_ref(int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
                        const ThreadSplit& t);
// The engine for isa (which must be cpu_supports()).
void gate_f32(Isa isa, int64_t count, const float* shortcut, const float* h, const float* gate, float* dst,
              const ThreadSplit& t = {});

}  // namespace m2d
