# libtbp_posesync: the PoseSync BEV encoder: projection geometry,
# spatial cross-attention, BEV self-attention and the stacked encoder, as LibTorch modules.
add_library(tbp_posesync SHARED
  posesync_ops.cc
  spatial_cross_attention.cc
  bev_self_attention.cc
  posesync_encoder.cc
  posesync_inference.cc)
target_link_libraries(tbp_posesync PUBLIC tbp_core tbp_geometry tbp_attention tbp_kernels tbp_options)
tbp_use_pch(tbp_posesync)
# The per-chunk loops (locations, copies, the scatter of a camera's samples) vectorise at -O3.
set_source_files_properties(posesync_inference.cc PROPERTIES COMPILE_OPTIONS "-O3")
