# Structure segmentation (Eigen) and phrase cutting. Never includes nets/.
m2d_module(phrase DEPS m2d_audio m2d_common Eigen3::Eigen)
