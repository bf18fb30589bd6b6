# libtbp_posesync: the PoseSync BEV encoder (architecture.md §2): projection geometry,
# spatial cross-attention, BEV self-attention and the stacked encoder, as LibTorch modules.
add_library(tbp_posesync SHARED
  posesync_ops.cc
  spatial_cross_attention.cc
  bev_self_attention.cc
  posesync_encoder.cc
  posesync_inference.cc)
target_link_libraries(tbp_posesync PUBLIC tbp_core tbp_labels tbp_attention PUBLIC tbp_kernels)
tbp_use_pch(tbp_posesync)

# The graph node, compiled into libtbp_stages.
target_sources(tbp_stages PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/posesync_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_posesync)
# The per-chunk loops (locations, copies, the scatter of a camera's samples) vectorise at -O3.
set_source_files_properties(posesync_inference.cc PROPERTIES COMPILE_OPTIONS "-O3")
