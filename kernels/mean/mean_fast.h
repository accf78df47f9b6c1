// Fast mean over the innermost axis (E's width and step means, mean.h): 16 (AVX-512) or 8
// (AVX2) rows per step, each lane one row, its elements gathered left to right and summed in
// fp32, then divided by len: the reference's order, so the result equals
// mean_f32_lastaxis_ref's bit for bit. Rows are E's short ones (len 4 in the paper graph).
#pragma once

#include "kernels/cpu_features.h"
#include "kernels/mean/mean.h"
#include "kernels/thread_split.h"

namespace m2d {

// Thread t takes a contiguous share of the rows (a.src, a.dst: all of them).
void mean_f32_lastaxis_avx512(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t);
void mean_f32_lastaxis_avx2(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t);
void mean_f32_lastaxis_rows_ref(const MeanShape& s, const MeanArgs& a, const ThreadSplit& t);
// The engine for isa (which must be cpu_supports()).
void mean_f32_lastaxis(Isa isa, const MeanShape& s, const MeanArgs& a, const ThreadSplit& t);

}  // namespace m2d
