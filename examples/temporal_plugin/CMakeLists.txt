# An out-of-tree temporal model for tbp, built against an installed tbp:
#
#   cmake --install build --prefix /opt/tbp                       # in the tbp tree
#   cmake -S examples/temporal_plugin -B build-example -DCMAKE_PREFIX_PATH=/opt/tbp
#   cmake --build build-example
#   /opt/tbp/bin/tbp_temporal_conformance --plugin build-example/libtbp_example_temporal.so
#   /opt/tbp/bin/tbp run --graph /opt/tbp/share/tbp/configs/tbp_former_tiny.pbtxt \
#       --overlay build-example/temporal_small_conv.pbtxt --dataroot WORLD --version v1.0-mini \
#       --split train --out OUT
cmake_minimum_required(VERSION 3.25)
project(tbp_example_temporal_plugin LANGUAGES CXX)

find_package(tbp REQUIRED)

tbp_add_temporal_plugin(tbp_example_temporal
  SOURCES small_conv_net.cc plugin.cc
  PROTOS small_conv_options.proto)

# The ablation overlay sits beside the library it names, so `plugin { path: ... }` resolves
# from the overlay's folder.
configure_file(temporal_small_conv.pbtxt ${CMAKE_CURRENT_BINARY_DIR}/temporal_small_conv.pbtxt COPYONLY)
