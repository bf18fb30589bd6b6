# libtbp_heads: the BEV decoder + output heads and the HD-map head as plain LibTorch modules
# (architecture.md §5); their nodes (HeadsNode, MapHeadNode) go into tbp_stages.
tbp_generate_protos(TBP_HEADS_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/heads_options.proto)
add_library(tbp_heads SHARED
  bev_decoder.cc
  ${TBP_HEADS_PROTO_SOURCES})
target_link_libraries(tbp_heads PUBLIC torch tbp_core tbp_model tbp_backbone tbp_distributed)
target_include_directories(tbp_heads PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_heads)

target_sources(tbp_stages PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/map_head_node.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/heads_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_heads)
