# libtbp_images: camera images prepared for the model (read, FIERY's resize-and-crop, the
# intrinsics that follow it, normalisation), independent of the graph: the ImageDecodeNode and
# the trainer's examples both use it.
add_library(tbp_images SHARED image_ops.cc)
target_include_directories(tbp_images PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_images PUBLIC torch tbp_core ${OpenCV_LIBS})
tbp_use_pch(tbp_images)
