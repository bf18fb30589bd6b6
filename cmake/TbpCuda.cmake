# The CUDA configuration (-DTBP_CUDA=ON, docs/gpu.md): the same sources against LibTorch 2.11
# from PyPI's torch wheel (scripts/setup_cuda.sh puts it in .venv-cuda) and CUDA 13.0.
#
# tbp_cuda_before_torch(): the CUDA language and the wheel's CMake package on the search path.
# tbp_cuda_after_torch():  makes the imported `torch` target safe to link everywhere:
#   - the wheel ships protobuf 3.13 and oneDNN 3 headers in torch/include, which would shadow
#     Debian's protobuf 3.21 (breaking every generated .pb.h) and oneDNN 2 (model/kernels/dense.cc
#     links Debian's libdnnl; the wheel's libtorch_cpu.so exports no dnnl_* symbols, so the two
#     stay apart at run time as long as the headers do). The target's include directories become
#     a staged copy of torch/include (symlinks) without google/, oneapi/ and dnnl*.h;
#   - the wheel brings its own libgomp.so.1: the tree's -fopenmp code links that one too, so a
#     process has one OpenMP runtime, the one at::set_num_threads reaches;
#   - every library of ${TORCH_LIBRARIES} (c10_cuda, the CUDA runtime, ...) is linked through
#     `torch`, so the tree's `target_link_libraries(... torch)` lines need no CUDA branch.

set(TBP_CUDA_HOME "/usr/local/cuda-13.0" CACHE PATH "The CUDA 13.0 toolkit of the CUDA configuration")
set(TBP_CUDA_TORCH_DIR "${CMAKE_SOURCE_DIR}/.venv-cuda/lib/python3.11/site-packages/torch"
    CACHE PATH "The torch 2.11 package whose LibTorch the CUDA configuration builds against")

macro(tbp_cuda_before_torch)
  if(NOT EXISTS "${TBP_CUDA_TORCH_DIR}/share/cmake/Torch/TorchConfig.cmake")
    message(FATAL_ERROR "TBP_CUDA: no LibTorch at ${TBP_CUDA_TORCH_DIR} (run `bash scripts/setup.sh --cuda`, "
                        "or set TBP_CUDA_TORCH_DIR to a torch 2.11 package)")
  endif()
  # No GPU to detect on the build machines: Hopper (H100) unless told otherwise.
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES 90)
  endif()
  if(NOT CMAKE_CUDA_COMPILER)
    set(CMAKE_CUDA_COMPILER "${TBP_CUDA_HOME}/bin/nvcc")
  endif()
  set(CUDAToolkit_ROOT "${TBP_CUDA_HOME}")
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  enable_language(CUDA)
  find_package(CUDAToolkit REQUIRED)
  # The wheel's CMake package switches CMAKE_CUDA_ARCHITECTURES off (it warns, then sets its own
  # nvcc flags for FindCUDA, which tbp does not use): held aside here, restored after it.
  set(TBP_CUDA_ARCHITECTURES "${CMAKE_CUDA_ARCHITECTURES}")
  unset(CMAKE_CUDA_ARCHITECTURES)
  unset(CMAKE_CUDA_ARCHITECTURES CACHE)
  # ... and reads its own list instead (90 -> 9.0).
  string(REGEX REPLACE "([0-9])([0-9])" "\\1.\\2" TORCH_CUDA_ARCH_LIST "${TBP_CUDA_ARCHITECTURES}")
  list(PREPEND CMAKE_PREFIX_PATH "${TBP_CUDA_TORCH_DIR}/share/cmake")
  # The wheel's package finds its libraries with find_library(... PATHS <wheel>/lib), which
  # looks in the system directories first, where Debian's libtorch-dev has a libc10.so (1.13):
  # pinned to the wheel's own.
  foreach(pin c10_LIBRARY:c10 C10_CUDA_LIBRARY:c10_cuda TORCH_LIBRARY:torch)
    string(REPLACE ":" ";" pin "${pin}")
    list(GET pin 0 variable)
    list(GET pin 1 library)
    set(${variable} "${TBP_CUDA_TORCH_DIR}/lib/lib${library}.so" CACHE FILEPATH "The wheel's lib${library}" FORCE)
  endforeach()
  # Found before the wheel's package, which otherwise defines protobuf::libprotobuf as an empty
  # stand-in (its own protobuf is inside libtorch_cpu) and the tree's .pb.cc files link nothing.
  find_package(Protobuf REQUIRED)
  add_compile_definitions(TBP_WITH_CUDA)
endmacro()

function(tbp_cuda_stage_torch_headers out_var)
  set(staged "${CMAKE_BINARY_DIR}/torch-include")
  file(MAKE_DIRECTORY "${staged}")
  file(GLOB entries RELATIVE "${TBP_CUDA_TORCH_DIR}/include" "${TBP_CUDA_TORCH_DIR}/include/*")
  foreach(entry ${entries})
    if(entry STREQUAL "google" OR entry STREQUAL "oneapi" OR entry MATCHES "^dnnl")
      continue()
    endif()
    file(CREATE_LINK "${TBP_CUDA_TORCH_DIR}/include/${entry}" "${staged}/${entry}" SYMBOLIC)
  endforeach()
  set(${out_var} "${staged}" PARENT_SCOPE)
endfunction()

macro(tbp_cuda_after_torch)
  set(CMAKE_CUDA_ARCHITECTURES "${TBP_CUDA_ARCHITECTURES}")
  if(NOT Torch_VERSION VERSION_EQUAL 2.11.0)
    message(FATAL_ERROR "TBP_CUDA: found LibTorch ${Torch_VERSION} at ${TBP_CUDA_TORCH_DIR}, expected 2.11.0")
  endif()
  tbp_cuda_stage_torch_headers(tbp_staged_torch_include)
  # torch and the wheel's libraries behind it (c10, torch_cpu, torch_cuda, ...) each name
  # torch/include: every one gets the staged copy in its place.
  foreach(target torch c10 c10_cuda torch_cpu torch_cuda)
    if(TARGET ${target})
      get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
      if(dirs)
        list(TRANSFORM dirs REPLACE "^${TBP_CUDA_TORCH_DIR}/include$" "${tbp_staged_torch_include}")
        list(REMOVE_DUPLICATES dirs)
        set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${dirs}")
      endif()
    endif()
  endforeach()
  set(tbp_torch_extra_libraries ${TORCH_LIBRARIES})
  list(REMOVE_ITEM tbp_torch_extra_libraries torch)
  set_property(TARGET torch APPEND PROPERTY INTERFACE_LINK_LIBRARIES ${tbp_torch_extra_libraries})
  set_property(TARGET OpenMP::OpenMP_CXX PROPERTY INTERFACE_LINK_LIBRARIES "${TBP_CUDA_TORCH_DIR}/lib/libgomp.so.1"
                                                                            Threads::Threads)
  # The wheel's libtorch*.so link libstdc++ statically and export its symbols (std::filesystem,
  # std::string, ...), without naming libstdc++.so.6 among their dependencies. A binary's own
  # dependencies come before libstdc++.so.6 in the loader's search order, so the tree's calls
  # would bind to those copies, which are not whole (std::filesystem::remove_all jumps to
  # address 0). Every binary of the tree therefore names libstdc++.so.6 first: all of the
  # process's std:: calls, LibTorch's too, reach Debian's one library.
  # The wheel's libtorch_cuda.so is linked as a linker flag, which the install RPATH does not
  # follow: an installed CUDA build finds LibTorch in the wheel it was built against.
  list(APPEND CMAKE_INSTALL_RPATH "${TBP_CUDA_TORCH_DIR}/lib")
  foreach(kind EXE SHARED MODULE)
    string(APPEND CMAKE_${kind}_LINKER_FLAGS " -Wl,--push-state,--no-as-needed -lstdc++ -Wl,--pop-state")
  endforeach()
  message(STATUS "TBP_CUDA: LibTorch ${Torch_VERSION} (${TBP_CUDA_TORCH_DIR}), CUDA ${CUDAToolkit_VERSION}, "
                 "architectures ${CMAKE_CUDA_ARCHITECTURES}")
endmacro()

# --- tbp_cuda_compile_check ------------------------------------------------------------
# What CI compiles of the CUDA configuration on every change (the whole CUDA build is too long
# for CI on two cores): every .cu file and every unit with a TBP_WITH_CUDA branch or the
# LibTorch compatibility header (core/torch_compat.h), each listed where it lives by
# tbp_cuda_check_sources(); scripts/check_layout.py fails a unit that has a branch and is not
# listed. The target is excluded from `all`, so a full CUDA build compiles each unit once.
function(tbp_cuda_check_sources)
  foreach(source ${ARGN})
    get_filename_component(abs ${source} ABSOLUTE)
    set_property(GLOBAL APPEND PROPERTY TBP_CUDA_CHECK_SOURCES ${abs})
  endforeach()
endfunction()

function(tbp_add_cuda_compile_check)
  if(NOT TBP_CUDA)
    return()
  endif()
  get_property(sources GLOBAL PROPERTY TBP_CUDA_CHECK_SOURCES)
  foreach(source ${sources})
    if(source MATCHES "\\.cu$")  # the torch PCH is C++ only
      set_source_files_properties(${source} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
    endif()
  endforeach()
  add_library(tbp_cuda_compile_check OBJECT EXCLUDE_FROM_ALL ${sources})
  set_target_properties(tbp_cuda_compile_check PROPERTIES CUDA_RUNTIME_LIBRARY Shared)
  target_include_directories(tbp_cuda_compile_check PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
  target_link_libraries(tbp_cuda_compile_check PRIVATE torch TBB::tbb protobuf::libprotobuf CUDA::cudart)
  # The units include generated .pb.h files: tbp_config (torch-free, quick) generates them.
  add_dependencies(tbp_cuda_compile_check tbp_config)
  tbp_use_pch(tbp_cuda_compile_check)
endfunction()
