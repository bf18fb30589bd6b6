# IdentityTemporalModel: the no-temporal-model baseline. The network and its options in a
# SHARED library (the tests link it), the registration in the run-time plugin.
tbp_generate_protos(TBP_IDENTITY_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/identity_options.proto)
add_library(tbp_identity_model SHARED
  identity_net.cc
  ${TBP_IDENTITY_PROTO_SOURCES})
target_link_libraries(tbp_identity_model PUBLIC torch tbp_core protobuf::libprotobuf)
target_include_directories(tbp_identity_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_identity_model)

tbp_add_plugin(tbp_temporal_identity SOURCES plugin.cc LIBS tbp_identity_model)
