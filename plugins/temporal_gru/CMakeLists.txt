# GruTemporalModel (FIERY's temporal block + spatial-GRU future prediction).
# The modules live in a shared library the tests link; the plugin MODULE is only the
# registration and the TemporalModel adapter.
tbp_generate_protos(TBP_GRU_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/gru_options.proto)
add_library(tbp_gru_model SHARED
  fiery_temporal.cc
  spatial_gru.cc
  gru_temporal_net.cc
  ${TBP_GRU_PROTO_SOURCES})
target_include_directories(tbp_gru_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_gru_model PUBLIC torch tbp_core tbp_distributed tbp_layers protobuf::libprotobuf)
tbp_use_pch(tbp_gru_model)

tbp_add_plugin(tbp_temporal_gru SOURCES plugin.cc LIBS tbp_gru_model)
