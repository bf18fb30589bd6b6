# The model's LibTorch modules, one library per part, knowing nothing of graphs: kernels,
# deformable attention, the image backbone, the PoseSync encoder, the lift-splat baseline, the
# BEV decoder and heads, and the TemporalModel interface the temporal plugins implement.
# A module is configured by its node's options message (stages/<node>/<node>_options.proto,
# generated into libtbp_options), the one thing of stages/ this part may use.
add_subdirectory(kernels)
add_subdirectory(layers)
add_subdirectory(attention)
add_subdirectory(backbone)
add_subdirectory(posesync)
add_subdirectory(lift_splat)
add_subdirectory(heads)

# libtbp_model: the model-part registry, seeded building, the one-file checkpoint, and the
# whole model a graph describes.
add_library(tbp_model SHARED
  model_part.cc
  batched_node.cc
  checkpoint.cc
  graph_model.cc)
target_include_directories(tbp_model PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_model PUBLIC torch tbp_core tbp_geometry tbp_backbone tbp_options protobuf::libprotobuf)
tbp_use_pch(tbp_model)
