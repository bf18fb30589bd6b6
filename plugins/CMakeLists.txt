# Plugins: MODULE libraries loaded at run time (core/plugin_loader).
#
# The temporal models the project ships, one folder plugins/temporal_<name>/ each, building
# libtbp_temporal_<name>.so. This list is the one place they are named: the conformance suite,
# the ablation test and the install rules take it from here, so a fifth model is a folder and
# a word in this list.
set(TBP_TEMPORAL_PLUGINS identity stpt gru conv3d)
set_property(GLOBAL PROPERTY TBP_TEMPORAL_PLUGINS ${TBP_TEMPORAL_PLUGINS})
foreach(name ${TBP_TEMPORAL_PLUGINS})
  add_subdirectory(temporal_${name})
endforeach()

# The plugin loader's test plugins (tests/core).
tbp_add_plugin(tbp_test_plugin SOURCES testing/test_plugin.cc PROTOS testing/test_plugin_options.proto)
tbp_add_plugin(tbp_test_abi_mismatch_plugin SOURCES testing/abi_mismatch_plugin.cc)
tbp_add_plugin(tbp_test_duplicate_node_plugin SOURCES testing/duplicate_node_plugin.cc)
add_library(tbp_test_not_a_plugin MODULE testing/not_a_plugin.cc)
