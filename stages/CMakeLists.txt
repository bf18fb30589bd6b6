# The nodes: one folder per node family, each node with its options proto beside it.
#
# libtbp_options: every node's options messages, generated into one small library of their own.
# They are the graph configs' schema, and also how the model's modules are configured (a
# module takes its node's options), so model/, eval/ and train/ may link this library and
# include its *_options.pb.h headers, but no node header.
tbp_generate_protos(TBP_STAGE_OPTION_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/common/common_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/nuscenes_source/nuscenes_source_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/image_decode/image_decode_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/backbone/backbone_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/posesync/posesync_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/lift_splat/lift_splat_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/temporal_buffer/temporal_buffer_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/temporal_model/temporal_model_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/heads/heads_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/postprocess/postprocess_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/labels/labels_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/metrics/metrics_options.proto)
add_library(tbp_options SHARED ${TBP_STAGE_OPTION_SOURCES})
target_include_directories(tbp_options PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_options PUBLIC tbp_core protobuf::libprotobuf)

# libtbp_stages: the built-in nodes, linked into the host. Shared, so registrations run
# when it loads and plugins can use the interfaces it defines.
add_library(tbp_stages SHARED
  stages.cc
  option_agreement.cc
  common/gather_node.cc
  common/tensor_dump_node.cc
  common/discard_node.cc
  nuscenes_source/nuscenes_source_node.cc
  image_decode/image_decode_node.cc
  backbone/backbone_node.cc
  posesync/posesync_node.cc
  lift_splat/lift_splat_node.cc
  temporal_buffer/frame_window.cc
  temporal_buffer/temporal_buffer_node.cc
  temporal_model/temporal_model_node.cc
  heads/heads_node.cc
  heads/map_head_node.cc
  postprocess/postprocess_node.cc
  labels/labels_node.cc
  metrics/metrics_node.cc)
target_link_libraries(tbp_stages PUBLIC
  tbp_core tbp_launch tbp_options tbp_geometry
  tbp_model tbp_backbone tbp_posesync tbp_lift_splat tbp_heads
  tbp_nuscenes tbp_images tbp_label_tensors tbp_tensor_metrics tbp_postprocess
  ${OpenCV_LIBS})
tbp_use_pch(tbp_stages)

# The demo's and the tests' nodes: a library of their own, neither linked into tbp nor installed.
add_subdirectory(demo)
