# libtbp_launch: the launcher's environment (RANK, WORLD_SIZE, ...), torch-free.
add_library(tbp_launch SHARED launch_environment.cc)
target_include_directories(tbp_launch PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_launch PUBLIC tbp_util)

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# libtbp_distributed: c10d's TCPStore and Gloo process group behind one handle (with NCCL's
# on a GPU in the CUDA configuration), a rank's GPU under torchrun, and the batch norm that
# synchronises its statistics across ranks.
add_library(tbp_distributed SHARED distributed.cc nccl_group.cc rank_device.cc sync_batch_norm.cc)
target_include_directories(tbp_distributed PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_distributed PUBLIC tbp_launch torch TBB::tbb protobuf::libprotobuf)
tbp_use_pch(tbp_distributed)
# What CI compiles of the CUDA configuration (cmake/TbpCuda.cmake).
tbp_cuda_check_sources(nccl_group.cc rank_device.cc)
