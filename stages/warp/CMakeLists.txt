# libtbp_warp: the 'Warp' ablation's lift-splat BEV encoder as a plain LibTorch module
# (architecture.md §9) and its options; LiftSplatNode is compiled into libtbp_stages.
tbp_generate_protos(TBP_WARP_PROTO_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/warp_options.proto)
add_library(tbp_warp SHARED
  lift_splat.cc
  ${TBP_WARP_PROTO_SOURCES})
target_include_directories(tbp_warp PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_warp PUBLIC torch tbp_core tbp_labels tbp_model)
tbp_use_pch(tbp_warp)

target_sources(tbp_stages PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/lift_splat_node.cc)
target_link_libraries(tbp_stages PUBLIC tbp_warp)
