# libtbp_image_files: reading a camera image file with every check a run makes (torch-free;
# `tbp check --images` uses it too).
add_library(tbp_image_files SHARED image_file.cc)
target_include_directories(tbp_image_files PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_image_files PUBLIC tbp_util ${OpenCV_LIBS})

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# libtbp_images: camera images prepared for the model (FIERY's resize-and-crop, the
# intrinsics that follow it, normalisation), independent of the graph: the ImageDecodeNode and
# the trainer's examples both use it.
add_library(tbp_images SHARED image_ops.cc)
target_include_directories(tbp_images PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_images PUBLIC tbp_image_files torch tbp_core ${OpenCV_LIBS})
tbp_use_pch(tbp_images)
