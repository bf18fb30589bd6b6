# libtbp_attention: multi-scale deformable attention as pure
# functions: grid_sample reference, fused CPU kernel with hand-written backward, naive loop,
# and in the CUDA configuration the CUDA kernel (ms_deform_attn_cuda.*) behind the same entry.
add_library(tbp_attention SHARED
  deformable_attention.cc
  ms_deform_attn_fused.cc)
target_include_directories(tbp_attention PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_attention PUBLIC torch tbp_core PRIVATE tbp_kernels)
tbp_use_pch(tbp_attention)
if(TBP_CUDA)
  target_sources(tbp_attention PRIVATE ms_deform_attn_cuda.cc ms_deform_attn_cuda.cu)
  # The .cu is torch-free; the shared PCH is a C++ one (torch headers), not for nvcc.
  set_source_files_properties(ms_deform_attn_cuda.cu PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  # One CUDA runtime in the process, the shared one LibTorch loads (CMake's default for a target
  # with CUDA sources is a private static copy).
  set_target_properties(tbp_attention PROPERTIES CUDA_RUNTIME_LIBRARY Shared)
  target_link_libraries(tbp_attention PRIVATE CUDA::cudart)
endif()
# What CI compiles of the CUDA configuration (cmake/TbpCuda.cmake).
tbp_cuda_check_sources(deformable_attention.cc ms_deform_attn_cuda.cc ms_deform_attn_cuda.cu)
