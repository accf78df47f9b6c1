// The melody extractor's per-frame spectrum step (audio/melody.cpp): the power and the magnitude
// of each bin of a real FFT's interleaved (re, im) output. melody_power_magnitude computes four
// bins per instruction (SSE2, every lane its own bin: IEEE products, sums and square roots, so
// the same bits as one bin at a time); melody_power_magnitude_ref is the one-bin-at-a-time twin
// that tests/phrase/test_melody.cpp compares it with, bit for bit, and m2d-bench times beside it.
#pragma once

namespace m2d {

// pw[k] = re_k * re_k + im_k * im_k, mag[k] = sqrt(pw[k]) for k < n; spec holds 2n floats.
void melody_power_magnitude(const float* spec, int n, float* pw, float* mag);
void melody_power_magnitude_ref(const float* spec, int n, float* pw, float* mag);

}  // namespace m2d
