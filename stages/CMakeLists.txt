# libtbp_stages: the built-in nodes, linked into the host. Shared, so registrations run
# when it loads and plugins can use the interfaces it defines.
tbp_generate_protos(TBP_STAGE_PROTO_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/common/common_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/demo/demo_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/dataset/dataset_options.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/image_decode/image_decode_options.proto)

add_library(tbp_stages SHARED
  stages.cc
  common/gather_node.cc
  common/tensor_dump_node.cc
  common/fault_inject_node.cc
  common/discard_node.cc
  demo/synthetic_tensor_source.cc
  demo/demo_nodes.cc
  dataset/nuscenes_source_node.cc
  image_decode/image_ops.cc
  image_decode/image_decode_node.cc
  ${TBP_STAGE_PROTO_SOURCES})
target_link_libraries(tbp_stages PUBLIC tbp_core tbp_nuscenes tbp_launch ${OpenCV_LIBS})
tbp_use_pch(tbp_stages)

# Libraries with their own CMakeLists: the nuScenes reader/checker and the synthetic world
# (torch-free), the label maker, the backbone and deformable attention.
add_subdirectory(nuscenes)
add_subdirectory(labels)
add_subdirectory(synthetic)
add_subdirectory(backbone)
add_subdirectory(kernels)
add_subdirectory(attention)
add_subdirectory(posesync)
# Model stages: each folder builds its module library and adds its nodes to tbp_stages
# (target_sources), so a folder owns everything about its part.
add_subdirectory(model)
add_subdirectory(temporal)
add_subdirectory(warp)
add_subdirectory(heads)
add_subdirectory(buffer)
add_subdirectory(metrics)
add_subdirectory(postprocess)
add_subdirectory(visualize)
add_subdirectory(evaluation)
add_subdirectory(train)
