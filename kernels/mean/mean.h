// mean family: the mean over the innermost axis. E uses it twice: the width (mel-band) mean
// [N,E,T',F'] -> f_t [N,E,T'] (rows = N*E*T', len = F'), and the step mean f_t -> u [N,E]
// (rows = N*E, len = T'). Summed left to right in fp32, then divided, as torch.mean on CPU
// does for short rows.
#pragma once

#include <cstdint>

namespace m2d {

struct MeanShape {
  int64_t rows, len;  // len >= 1
};

struct MeanArgs {
  const float* src;  // [rows][len]
  float* dst;        // [rows]; must not alias src unless len == 1
};

using MeanFn = void (*)(const MeanShape&, const MeanArgs&);

void mean_f32_lastaxis_ref(const MeanShape& s, const MeanArgs& a);

}  // namespace m2d
