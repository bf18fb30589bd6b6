# Evaluation: FIERY's instance post-processing, the BEV metrics, and pictures and videos.
add_subdirectory(metrics)
if(NOT TBP_TORCH_FREE_ONLY)
  add_subdirectory(postprocess)
  add_subdirectory(visualize)
endif()
