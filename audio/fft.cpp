#include "audio/fft.h"

#include <fftw3.h>

#include <mutex>
#include <string>

#include "common/error.h"

namespace m2d {
namespace {

// The one process-wide object of the audio module: FFTW's planner (and plan destruction)
// must not run in two threads at once; execution needs no lock.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

FftBuffer::FftBuffer(size_t floats) : size_(floats) {
  data_ = static_cast<float*>(fftwf_malloc(sizeof(float) * (floats ? floats : 1)));
  if (!data_) throw Error(Status::out_of_memory, "fft: cannot allocate " + std::to_string(floats) + " floats");
  for (size_t i = 0; i < floats; ++i) data_[i] = 0.f;
}

FftBuffer::~FftBuffer() {
  if (data_) fftwf_free(data_);
}

FftBuffer& FftBuffer::operator=(FftBuffer&& other) noexcept {
  if (this != &other) {
    if (data_) fftwf_free(data_);
    data_ = other.data_;
    size_ = other.size_;
    other.data_ = nullptr;
    other.size_ = 0;
  }
  return *this;
}

RealFft::RealFft(int n) : n_(n) {
  if (n < 2) throw Error(Status::bad_argument, "fft: size " + std::to_string(n) + " is not >= 2");
  FftBuffer in(static_cast<size_t>(n)), out(2 * static_cast<size_t>(n / 2 + 1));
  std::lock_guard<std::mutex> lock(planner_mutex());
  // FFTW_ESTIMATE: planning in microseconds and deterministic; MEASURE would make results depend
  // on timing noise and cost far more than it saves for a few thousand frames.
  forward_plan_ = fftwf_plan_dft_r2c_1d(n, in.data(), reinterpret_cast<fftwf_complex*>(out.data()), FFTW_ESTIMATE);
  inverse_plan_ = fftwf_plan_dft_c2r_1d(n, reinterpret_cast<fftwf_complex*>(out.data()), in.data(), FFTW_ESTIMATE);
  if (!forward_plan_ || !inverse_plan_) {
    if (forward_plan_) fftwf_destroy_plan(static_cast<fftwf_plan>(forward_plan_));
    if (inverse_plan_) fftwf_destroy_plan(static_cast<fftwf_plan>(inverse_plan_));
    throw Error(Status::internal, "fft: FFTW made no plan for size " + std::to_string(n));
  }
}

RealFft::~RealFft() {
  std::lock_guard<std::mutex> lock(planner_mutex());
  fftwf_destroy_plan(static_cast<fftwf_plan>(forward_plan_));
  fftwf_destroy_plan(static_cast<fftwf_plan>(inverse_plan_));
}

void RealFft::forward(float* src, float* dst) const {
  fftwf_execute_dft_r2c(static_cast<fftwf_plan>(forward_plan_), src, reinterpret_cast<fftwf_complex*>(dst));
}

void RealFft::inverse(float* src, float* dst) const {
  fftwf_execute_dft_c2r(static_cast<fftwf_plan>(inverse_plan_), reinterpret_cast<fftwf_complex*>(src), dst);
}

}  // namespace m2d
