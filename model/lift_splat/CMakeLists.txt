# libtbp_lift_splat: the 'Warp' ablation's lift-splat BEV encoder as a plain LibTorch module.
add_library(tbp_lift_splat SHARED lift_splat.cc)
target_include_directories(tbp_lift_splat PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_lift_splat PUBLIC torch tbp_core tbp_geometry tbp_model tbp_options)
tbp_use_pch(tbp_lift_splat)
