# libtbp_model: model-part registry, seeded building and the one-file checkpoint; the
# model stages' shared options (model_options.proto).
tbp_generate_protos(TBP_MODEL_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/model_options.proto)
add_library(tbp_model SHARED
  model_part.cc
  checkpoint.cc
  graph_model.cc
  ${TBP_MODEL_PROTO_SOURCES})
target_include_directories(tbp_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_model PUBLIC torch tbp_core tbp_backbone protobuf::libprotobuf)
tbp_use_pch(tbp_model)
target_link_libraries(tbp_stages PUBLIC tbp_model)
