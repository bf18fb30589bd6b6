# Evaluation nodes (labels in the graph, the metrics sink), compiled into libtbp_stages; the
# options are generated into their own small library.
tbp_generate_protos(TBP_EVALUATION_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/evaluation_options.proto)
add_library(tbp_evaluation_options SHARED ${TBP_EVALUATION_PROTO_SOURCES})
target_include_directories(tbp_evaluation_options PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_evaluation_options PUBLIC tbp_model protobuf::libprotobuf)

target_sources(tbp_stages PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/labels_node.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/metrics_node.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/evaluation_graph.cc)
target_link_libraries(tbp_stages PUBLIC tbp_evaluation_options tbp_labels tbp_metrics tbp_postprocess)
