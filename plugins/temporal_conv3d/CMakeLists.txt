# MotionNet-style temporal model. The modules and their options live in
# libtbp_conv3d_model (tests link it); the plugin is only the registration + adapter.
tbp_generate_protos(TBP_CONV3D_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/conv3d_options.proto)
add_library(tbp_conv3d_model SHARED
  stpn.cc
  conv3d_net.cc
  ${TBP_CONV3D_PROTO_SOURCES})
target_link_libraries(tbp_conv3d_model PUBLIC torch tbp_core tbp_distributed tbp_layers protobuf::libprotobuf)
target_include_directories(tbp_conv3d_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_conv3d_model)

tbp_add_plugin(tbp_temporal_conv3d SOURCES plugin.cc LIBS tbp_conv3d_model)
