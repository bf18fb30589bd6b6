# libtbp_metrics: FIERY's BEV metrics (vehicle IoU, VPQ/VRQ/VSQ at short and long range,
# hd-map IoU) as summable counts; used by `tbp metrics`. Plain LibTorch, no graph.
add_library(tbp_metrics SHARED bev_metrics.cc)
target_include_directories(tbp_metrics PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_metrics PUBLIC torch tbp_core PRIVATE nlohmann_json::nlohmann_json)
tbp_use_pch(tbp_metrics)
