# libtbp_metrics: FIERY's BEV metrics (vehicle IoU, VPQ/VRQ/VSQ at short and long range,
# hd-map IoU) as summable counts, on plain memory; torch-free.
add_library(tbp_metrics SHARED bev_metrics.cc)
target_include_directories(tbp_metrics PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_metrics PUBLIC tbp_util PRIVATE nlohmann_json::nlohmann_json)

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# libtbp_tensor_metrics: the same on tensors, for the metrics node and `tbp metrics`.
add_library(tbp_tensor_metrics SHARED tensor_metrics.cc)
target_link_libraries(tbp_tensor_metrics PUBLIC tbp_metrics torch tbp_core)
tbp_use_pch(tbp_tensor_metrics)
