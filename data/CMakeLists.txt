# Data: the nuScenes reader and checker, the synthetic world (both torch-free), camera images
# prepared for the model, and the FIERY-protocol label maker.
add_subdirectory(nuscenes)
add_subdirectory(images)
add_subdirectory(synthetic)
add_subdirectory(labels)
