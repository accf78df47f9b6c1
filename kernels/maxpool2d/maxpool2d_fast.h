// Fast maxpool2d for E's stem pool (3x3, stride 2, pad 1, floor mode; torch.nn.MaxPool2d):
// per output row, the vertical max of the (up to) three input rows is taken on vectors at input
// offsets 2*ox-1 and 2*ox+1, and the even / odd lanes are split with permutes for the
// horizontal max; lanes outside the image load -inf. Max is exact, so the result equals
// maxpool2d_f32_nchw_ref's (up to the sign of a tie between -0 and +0). Other windows run the
// reference.
#pragma once

#include "kernels/cpu_features.h"
#include "kernels/maxpool2d/maxpool2d.h"
#include "kernels/thread_split.h"

namespace m2d {

// True for the 3x3 / 2 / pad 1 window the SIMD engines take.
bool maxpool2d_fast_applies(const Maxpool2dShape& s);
// Thread t takes a contiguous share of the n * c planes (a.src, a.dst: the whole batch).
void maxpool2d_f32_3x3s2_avx512(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t);
void maxpool2d_f32_3x3s2_avx2(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t);
// The reference on thread t's share of the planes (every window, every ISA's fallback).
void maxpool2d_f32_planes_ref(const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t);
// The engine for isa (which must be cpu_supports()): SIMD when it applies, else the reference.
void maxpool2d_f32(Isa isa, const Maxpool2dShape& s, const Maxpool2dArgs& a, const ThreadSplit& t);

}  // namespace m2d
