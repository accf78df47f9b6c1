# Pure compute: no I/O, no allocation, no threads of their own, no logging.
m2d_module(kernels DEPS m2d_common)
