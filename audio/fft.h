// Real-input FFT of one size through FFTW3 (float). The plan is made once, in the constructor,
// under a process-wide mutex (FFTW's planner is not thread-safe; fftw.org "Thread safety"), and
// then executed with fftwf_execute_dft_r2c on caller buffers, which FFTW allows from any number
// of threads at once. Buffers must come from FftBuffer (fftwf_malloc) so that their alignment
// matches the one the plan was made for.
#pragma once

#include <complex>
#include <cstddef>

namespace m2d {

// An fftwf_malloc'd float array (SIMD-aligned); move-only.
class FftBuffer {
 public:
  FftBuffer() = default;
  explicit FftBuffer(size_t floats);
  ~FftBuffer();
  FftBuffer(FftBuffer&& other) noexcept : data_(other.data_), size_(other.size_) {
    other.data_ = nullptr;
    other.size_ = 0;
  }
  FftBuffer& operator=(FftBuffer&& other) noexcept;
  FftBuffer(const FftBuffer&) = delete;
  FftBuffer& operator=(const FftBuffer&) = delete;
  float* data() { return data_; }
  const float* data() const { return data_; }
  size_t size() const { return size_; }

 private:
  float* data_ = nullptr;
  size_t size_ = 0;
};

class RealFft {
 public:
  // n >= 2. Throws Error(bad_argument) otherwise, Error(internal) if FFTW makes no plan.
  explicit RealFft(int n);
  ~RealFft();
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  int size() const { return n_; }
  int bins() const { return n_ / 2 + 1; }
  // Forward: src [n] floats -> dst [n/2+1] complex as interleaved (re, im) floats, 2*(n/2+1).
  // Thread-safe; src is not modified. Both from FftBuffer.
  void forward(float* src, float* dst) const;
  // Inverse (unnormalised, FFTW's convention): src [n/2+1] complex -> dst [n] floats.
  // src is overwritten (FFTW's c2r destroys its input).
  void inverse(float* src, float* dst) const;

 private:
  int n_;
  void* forward_plan_ = nullptr;
  void* inverse_plan_ = nullptr;
};

}  // namespace m2d
