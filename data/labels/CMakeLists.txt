# libtbp_labels: FIERY-protocol labels (vehicle segmentation, instances, centre, offset,
# flow, HD map) from annotated boxes and ego poses. Independent of how data is read.
add_library(tbp_labels SHARED
  ego_motion.cc
  bev_warp.cc
  box_raster.cc
  instance_targets.cc
  label_builder.cc
  map_expansion.cc
  dataset_labels.cc)
target_link_libraries(tbp_labels PUBLIC tbp_core tbp_geometry tbp_nuscenes Eigen3::Eigen ${OpenCV_LIBS}
                      PRIVATE nlohmann_json::nlohmann_json)
tbp_use_pch(tbp_labels)
