# Decode, resample, STFT, mel, onset, tempo and beats, melody. Never includes nets/.
# m2d_kernels only for cpu_features (the resampler's AVX2 dot product is picked at run time).
m2d_module(audio DEPS m2d_common m2d_kernels Eigen3::Eigen PkgConfig::FFTW3F PkgConfig::SNDFILE PkgConfig::SOXR)
