# libtbp_attention: multi-scale deformable attention as pure
# functions: grid_sample reference, fused CPU kernel with hand-written backward, naive loop.
add_library(tbp_attention SHARED
  deformable_attention.cc
  ms_deform_attn_fused.cc)
target_include_directories(tbp_attention PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_attention PUBLIC torch tbp_core PRIVATE tbp_kernels)
tbp_use_pch(tbp_attention)
