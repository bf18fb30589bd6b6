# The temporal-model interface (temporal_model.h, implemented by plugins) and its node.
tbp_generate_protos(TBP_TEMPORAL_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/temporal_options.proto)
add_library(tbp_temporal SHARED ${TBP_TEMPORAL_PROTO_SOURCES})
target_include_directories(tbp_temporal PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_temporal PUBLIC tbp_model protobuf::libprotobuf)

target_sources(tbp_stages PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/temporal_model_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_temporal)
