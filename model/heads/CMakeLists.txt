# libtbp_heads: the BEV decoder + output heads and the HD-map head as plain LibTorch modules.
add_library(tbp_heads SHARED bev_decoder.cc)
target_link_libraries(tbp_heads PUBLIC torch tbp_core tbp_model tbp_backbone tbp_distributed tbp_options)
target_include_directories(tbp_heads PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
tbp_use_pch(tbp_heads)
