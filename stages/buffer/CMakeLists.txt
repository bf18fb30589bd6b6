# libtbp_buffer: the temporal buffer's window logic (frame_window) and its options; the
# TemporalBufferNode itself goes into tbp_stages like the other model stages' nodes.
tbp_generate_protos(TBP_BUFFER_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/buffer_options.proto)
add_library(tbp_buffer SHARED
  frame_window.cc
  ${TBP_BUFFER_PROTO_SOURCES})
target_include_directories(tbp_buffer PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_buffer PUBLIC torch tbp_core tbp_labels tbp_model tbp_nuscenes)
tbp_use_pch(tbp_buffer)
target_sources(tbp_stages PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/temporal_buffer_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_buffer)
