# Decode, resample, STFT, mel, onset, tempo and beats, melody. Never includes nets/.
m2d_module(audio DEPS m2d_common PkgConfig::FFTW3F PkgConfig::SNDFILE PkgConfig::SOXR)
