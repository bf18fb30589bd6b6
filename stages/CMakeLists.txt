# libtbp_stages: the built-in nodes, linked into the host. Shared, so registrations run
# when it loads and plugins can use the interfaces it defines.
tbp_generate_protos(TBP_STAGE_PROTO_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/common/common_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/demo/demo_options.proto)

add_library(tbp_stages SHARED
  stages.cc
  common/gather_node.cc
  common/tensor_dump_node.cc
  common/fault_inject_node.cc
  common/discard_node.cc
  demo/synthetic_tensor_source.cc
  demo/demo_nodes.cc
  ${TBP_STAGE_PROTO_SOURCES})
target_link_libraries(tbp_stages PUBLIC tbp_core)
tbp_use_pch(tbp_stages)

# Torch-free libraries with their own CMakeLists (dataset reader/checker, synthetic world);
# each is added when its folder exists.
foreach(sub nuscenes synthetic)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
