# Data: the nuScenes reader and checker, the synthetic world (both torch-free), camera images
# prepared for the model, and the FIERY-protocol label maker.
add_subdirectory(nuscenes)
if(NOT TBP_TORCH_FREE_ONLY)
  add_subdirectory(images)
endif()
add_subdirectory(synthetic)
add_subdirectory(labels)
