# STPT temporal model: the modules in a SHARED library (linked by the tests), the
# registration + TemporalModel adapter in the run-time plugin.
tbp_generate_protos(STPT_PROTO_SRCS ${CMAKE_CURRENT_SOURCE_DIR}/stpt_options.proto)
add_library(tbp_stpt_model SHARED
  swin.cc
  swin_inference.cc
  stpt.cc
  ${STPT_PROTO_SRCS})
target_link_libraries(tbp_stpt_model PUBLIC torch tbp_core tbp_distributed protobuf::libprotobuf PRIVATE tbp_kernels)
target_include_directories(tbp_stpt_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_stpt_model)

tbp_add_plugin(tbp_temporal_stpt SOURCES plugin.cc LIBS tbp_stpt_model)
