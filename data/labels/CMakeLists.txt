# libtbp_labels: FIERY-protocol labels (vehicle segmentation, instances, centre, offset,
# flow, HD map) from annotated boxes and ego poses, as plain arrays. Independent of how data
# is read, and torch-free.
add_library(tbp_labels SHARED
  ego_motion.cc
  grid_warp.cc
  box_raster.cc
  instance_targets.cc
  label_builder.cc
  map_expansion.cc
  dataset_labels.cc)
target_include_directories(tbp_labels PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_labels PUBLIC tbp_util tbp_rigid tbp_nuscenes Eigen3::Eigen ${OpenCV_LIBS}
                      PRIVATE nlohmann_json::nlohmann_json)

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# libtbp_label_tensors: the labels as tensors, and the warp of BEV feature tensors
# (bev_warp.h) that the temporal buffer and the trainer use.
add_library(tbp_label_tensors SHARED
  bev_warp.cc
  label_tensors.cc)
target_link_libraries(tbp_label_tensors PUBLIC tbp_labels tbp_core torch)
tbp_use_pch(tbp_label_tensors)
