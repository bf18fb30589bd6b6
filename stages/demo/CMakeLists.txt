# libtbp_demo_nodes: the engine demo's and the tests' nodes, with their options
# (demo_registration.h). Not linked into tbp and not installed: the tests and
# benchmarks that use them link it, and libtbp_demo.so loads them into tbp from the tree
# (configs/demo.pbtxt names it).
tbp_generate_protos(TBP_DEMO_OPTION_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/demo_options.proto)
add_library(tbp_demo_nodes SHARED
  demo_registration.cc
  synthetic_tensor_source.cc
  demo_nodes.cc
  fault_inject_node.cc
  ${TBP_DEMO_OPTION_SOURCES})
target_include_directories(tbp_demo_nodes PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_demo_nodes PUBLIC tbp_core protobuf::libprotobuf)
set_target_properties(tbp_demo_nodes PROPERTIES TBP_NOT_INSTALLED ON)
tbp_use_pch(tbp_demo_nodes)
tbp_add_plugin(tbp_demo SOURCES demo_plugin.cc LIBS tbp_demo_nodes)
