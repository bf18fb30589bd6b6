# Evaluation: FIERY's instance post-processing, the BEV metrics, and pictures and videos.
add_subdirectory(postprocess)
add_subdirectory(metrics)
add_subdirectory(visualize)
