# The oneDNN backend (-DM2D_WITH_ONEDNN=ON): convolutions through Debian's libdnnl (2.x).
m2d_module(onednn DEPS m2d_kernels m2d_common DNNL::dnnl)
