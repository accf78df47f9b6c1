# Dance library, sequence decoding, motion assembly, dance-beat evaluation, choreography JSON.
# zlib: gzip BVH input (dance/bvh_read.cpp); Eigen: the rest-pose alignment of a retarget.
find_package(ZLIB REQUIRED)
m2d_module(dance DEPS m2d_nets m2d_phrase m2d_common ZLIB::ZLIB Eigen3::Eigen)
