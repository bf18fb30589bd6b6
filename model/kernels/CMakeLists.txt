# libtbp_kernels: CPU compute for the model's inference paths, on plain float buffers: matmuls
# (dense.h; Debian's oneDNN 2 in the default configuration, LibTorch's own in the CUDA one,
# dense_aten.cc says why) and ISA-dispatched vector kernels (vector_kernels.h), both torch-free
# in their interface, and the adapters that feed them a module's parameters (module_kernels.h).
if(TBP_CUDA)
  add_library(tbp_kernels SHARED dense_aten.cc vector_kernels.cc module_kernels.cc)
  target_include_directories(tbp_kernels PUBLIC ${CMAKE_SOURCE_DIR})
  target_link_libraries(tbp_kernels PUBLIC torch)
else()
  find_path(DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp REQUIRED)
  find_library(DNNL_LIBRARY dnnl REQUIRED)
  add_library(tbp_kernels SHARED dense.cc vector_kernels.cc module_kernels.cc)
  target_include_directories(tbp_kernels PUBLIC ${CMAKE_SOURCE_DIR} PRIVATE ${DNNL_INCLUDE_DIR})
  target_link_libraries(tbp_kernels PUBLIC torch PRIVATE ${DNNL_LIBRARY})
endif()
tbp_cuda_check_sources(dense_aten.cc)
tbp_use_pch(tbp_kernels)
# The vector loops need -O3's vectoriser, FMA contraction (ISO C++ mode turns it off), and no
# trapping math or errno (as LibTorch itself is built), without which conditional float work is
# not turned into selects; their reductions use OpenMP's simd pragmas (the build's -fopenmp).
set_source_files_properties(vector_kernels.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=fast;-fno-trapping-math;-fno-math-errno")
set_source_files_properties(vector_kernels.cc dense.cc PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
