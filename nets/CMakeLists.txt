# Weight file, graph plans (E, D1-D3, P), weight packing, activation arena.
m2d_module(nets DEPS m2d_kernels m2d_common PkgConfig::XXHASH)
