# libtbp_visualize: pictures of BEV instance maps (PNG) and scene videos, from tensors and
# camera images; no graph. Used by `tbp visualize` and the picture option of `tbp eval`.
add_library(tbp_visualize SHARED
  bev_render.cc
  compose.cc
  scene_video.cc
  sample_picture.cc
  index_page.cc)
target_link_libraries(tbp_visualize PUBLIC torch tbp_core ${OpenCV_LIBS})
target_include_directories(tbp_visualize PUBLIC ${CMAKE_SOURCE_DIR})
tbp_use_pch(tbp_visualize)
