# The C API (include/m2d.h): part of libm2d.a and libm2d.so like every module.
m2d_module(capi DEPS m2d_dance m2d_audio m2d_nets m2d_common)
target_include_directories(m2d_capi PUBLIC ${PROJECT_SOURCE_DIR}/include)
