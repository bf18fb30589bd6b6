# libtbp_postprocess: FIERY's instance post-processing (per-frame centres and grouping,
# temporally consistent ids, its own Hungarian) as plain LibTorch / C++; its node
# (PostprocessNode) goes into tbp_stages.
tbp_generate_protos(TBP_POSTPROCESS_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/postprocess_options.proto)
add_library(tbp_postprocess SHARED
  hungarian.cc
  instance_postprocess.cc
  ${TBP_POSTPROCESS_PROTO_SOURCES})
target_link_libraries(tbp_postprocess PUBLIC torch tbp_core)
target_include_directories(tbp_postprocess PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_postprocess)

target_sources(tbp_stages PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/postprocess_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_postprocess)
