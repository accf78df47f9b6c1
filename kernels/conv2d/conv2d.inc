// The only list of conv2d variants, fastest first: M2D_KERNEL(name, isa, weight layout, applies,
// scratch floats per thread).
// It expands into the declarations, the dispatch table, the tests and the m2d-bench entries.
#if M2D_HAS_AVX512
M2D_KERNEL(conv2d_f32_mono_avx512,      Isa::avx512, Conv2dLayout::gemm8, conv2d_mono_applies, conv2d_mono_scratch_floats)
M2D_KERNEL(conv2d_f32_winograd43_avx512, Isa::avx512, Conv2dLayout::winograd43, winograd43_applies, winograd43_scratch_floats)
M2D_KERNEL(conv2d_f32_winograd_avx512,  Isa::avx512, Conv2dLayout::winograd, winograd_applies, winograd_scratch_floats)
M2D_KERNEL(conv2d_f32_nchw_gemm_avx512, Isa::avx512, Conv2dLayout::gemm8, conv2d_applies_any, conv2d_gemm_scratch_floats)
#endif
#if M2D_HAS_AVX2
M2D_KERNEL(conv2d_f32_nchw_gemm_avx2,   Isa::avx2,   Conv2dLayout::gemm8, conv2d_applies_any, conv2d_gemm_scratch_floats)
#endif
M2D_KERNEL(conv2d_f32_nchw_gemm_scalar, Isa::scalar, Conv2dLayout::gemm8, conv2d_applies_any, conv2d_gemm_scratch_floats)
M2D_KERNEL(conv2d_f32_mono_scalar,      Isa::scalar, Conv2dLayout::gemm8, conv2d_mono_applies, conv2d_mono_scratch_floats)
M2D_KERNEL(conv2d_f32_winograd_scalar,  Isa::scalar, Conv2dLayout::winograd, winograd_applies, winograd_scratch_floats)
M2D_KERNEL(conv2d_f32_winograd43_scalar, Isa::scalar, Conv2dLayout::winograd43, winograd43_applies, winograd43_scratch_floats)
M2D_KERNEL(conv2d_f32_nchw_ref_split,   Isa::scalar, Conv2dLayout::oihw,  conv2d_applies_any, conv2d_no_scratch)
