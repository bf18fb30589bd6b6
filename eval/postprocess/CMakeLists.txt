# libtbp_postprocess: FIERY's instance post-processing (per-frame centres and grouping,
# temporally consistent ids, its own Hungarian) as plain LibTorch / C++, and the alternative
# for future frames that moves the present instances by the flow (flow_warp_instances.h).
add_library(tbp_postprocess SHARED
  hungarian.cc
  instance_postprocess.cc
  flow_warp_instances.cc)
target_link_libraries(tbp_postprocess PUBLIC torch tbp_core tbp_options)
target_include_directories(tbp_postprocess PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_postprocess)
