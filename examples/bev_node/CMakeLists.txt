# An out-of-tree node with weights for tbp, built against an installed tbp:
#
#   cmake --install build --prefix /opt/tbp                       # in the tbp tree
#   cmake -S examples/bev_node -B build-bev-node -DCMAKE_PREFIX_PATH=/opt/tbp
#   cmake --build build-bev-node
#   /opt/tbp/bin/tbp train --graph /opt/tbp/share/tbp/configs/tbp_former_tiny.pbtxt \
#       --overlay build-bev-node/bev_residual.pbtxt --dataroot WORLD --version v1.0-mini \
#       --split train --out OUT
cmake_minimum_required(VERSION 3.25)
project(tbp_example_bev_node LANGUAGES CXX)

find_package(tbp REQUIRED)

# tbp::stages: the node reaches the model-part registry and the batched-node interface
# (model/), not only the engine.
tbp_add_plugin(tbp_example_bev_node
  SOURCES residual_block.cc bev_residual_node.cc plugin.cc
  PROTOS bev_residual_options.proto
  LIBS tbp::stages)

# The overlay sits beside the library it names, so `plugin { path: ... }` resolves from the
# overlay's folder.
configure_file(bev_residual.pbtxt ${CMAKE_CURRENT_BINARY_DIR}/bev_residual.pbtxt COPYONLY)
