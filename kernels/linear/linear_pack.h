// Fast linear variants (P, and D1's first layer, whose 1x1 input makes it a linear layer).
// dst[n][out] = act(src[n][in] . W^T + bias + residual). Weights packed once at load as column
// panels [ceil(out/32)][in][32] (zero columns past out), so a panel's k-th row is two zmm loads.
// Rows of src are broadcast straight from src (no activation packing): at batch 1 the layer is a
// GEMV bound by streaming W once, and the same loop serves batch 32 with 8 rows per pass.
#pragma once

#include <cstddef>
#include <cstdint>

#include "kernels/cpu_features.h"
#include "kernels/linear/linear.h"
#include "kernels/thread_split.h"

namespace m2d {

constexpr int kLinearNr = 32;  // output features per panel
constexpr int kLinearMr = 8;   // batch rows per pass

size_t linear_packed_floats(int in, int out);
// From PyTorch's [out][in].
void linear_pack_out_in(int in, int out, const float* w, float* packed);
// From a [in][out] matrix (ConvTranspose2d weights [c_in][c_out*k*k] on a 1x1 input).
void linear_pack_in_out(int in, int out, const float* w, float* packed);

// a.weights = the packed panels; no scratch. Each thread takes a contiguous share of panels and,
// where t.claims is set (nets/exec.h exec_parallel_balanced), the unclaimed panels of a slower
// thread's share down to the last (kernels/work_claims.h, leave 0): a panel's work is streaming
// its weights, its outputs are a few floats, so there is nothing to keep in the owner's cache.
// Who computes a panel changes no bit.
constexpr int64_t kLinearLeave = 0;
void linear_f32_panels_avx512(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t);
void linear_f32_panels_avx2(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t);
void linear_f32_panels_scalar(const LinearShape& s, const LinearArgs& a, const ThreadSplit& t);
// The engine for isa (which must be cpu_supports()).
void linear_f32_panels(Isa isa, const LinearShape& s, const LinearArgs& a, const ThreadSplit& t);

}  // namespace m2d
