// One bin at a time: the reference twin of melody_power_magnitude (audio/melody_kernels.h).
#include <cmath>

#include "audio/melody_kernels.h"

namespace m2d {

void melody_power_magnitude_ref(const float* spec, int n, float* pw, float* mag) {
  for (int k = 0; k < n; ++k) {
    const float re = spec[2 * k], im = spec[2 * k + 1];
    const float p = re * re + im * im;
    pw[k] = p;
    mag[k] = std::sqrt(p);
  }
}

}  // namespace m2d
