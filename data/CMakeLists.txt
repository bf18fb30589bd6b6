# Data: the nuScenes reader and checker, the synthetic world (both torch-free), and the
# FIERY-protocol label maker.
add_subdirectory(nuscenes)
add_subdirectory(synthetic)
add_subdirectory(labels)
