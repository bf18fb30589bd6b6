# Plugins: MODULE libraries loaded at run time (core/plugin_loader). The temporal models
# (issue 5) go in plugins/temporal_*; plugins/testing holds the loader's test plugins.
tbp_add_plugin(tbp_test_plugin
  SOURCES testing/test_plugin.cc
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/testing/test_plugin_options.proto)
tbp_add_plugin(tbp_test_abi_mismatch_plugin SOURCES testing/abi_mismatch_plugin.cc)
tbp_add_plugin(tbp_test_duplicate_node_plugin SOURCES testing/duplicate_node_plugin.cc)
add_library(tbp_test_not_a_plugin MODULE testing/not_a_plugin.cc)

# Temporal models (the TemporalModel interface, stages/temporal/temporal_model.h).
tbp_add_plugin(tbp_temporal_identity SOURCES temporal_identity/identity_temporal_model.cc
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/temporal_identity/identity_options.proto)
add_subdirectory(temporal_stpt)
add_subdirectory(temporal_gru)
add_subdirectory(temporal_conv3d)
