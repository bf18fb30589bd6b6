# libtbp_attention: multi-scale deformable attention (architecture.md §2.4) as pure
# functions: grid_sample reference, fused CPU kernel with hand-written backward, naive loop.
add_library(tbp_attention SHARED
  deformable_attention.cc
  ms_deform_attn_fused.cc)
target_include_directories(tbp_attention PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_attention PUBLIC torch tbp_core PRIVATE tbp_kernels)
tbp_use_pch(tbp_attention)

# Reference vs fused, forward+backward, paper-like sizes; prints the speed ratio. A
# measurement, never a test.
add_executable(tbp_bench_deform_attn bench_deform_attn.cc)
target_include_directories(tbp_bench_deform_attn PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_deform_attn PRIVATE tbp_attention benchmark::benchmark)
tbp_use_pch(tbp_bench_deform_attn)
