cmake_minimum_required(VERSION 3.25)
project(tbp VERSION 0.1.0 LANGUAGES CXX)

# tbp: TBP-Former as a dataflow pipeline on oneTBB flow graphs with a plugin model.
# Layout (docs/layout.md): each part includes only the parts below it (scripts/check_layout.py,
# run by ctest). From the bottom: core/ (the engine), geometry/, model/ (LibTorch modules), data/ (nuScenes, the synthetic world, labels), eval/ (post-processing, metrics,
# pictures), stages/ (the nodes, linked into the host as libtbp_stages.so), plugins/ (MODULE
# libraries loaded at run time), train/, apps/ and bench/.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# One set of flags for every target (executables included: -fPIC, not -fPIE) so that the
# one torch precompiled header is reusable everywhere.
string(APPEND CMAKE_CXX_FLAGS " -fPIC")
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")
# Binaries and plugins land side by side so `tbp` finds plugins next to itself.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
# Installed binaries find their libraries and plugins in ../lib (cmake/TbpInstall.cmake).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../lib")
# ... and LibTorch, TBB or OpenCV where this build found them, if that is off the system path.
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# ccache, made to work with the precompiled header: it must see the PCH in preprocessed
# output (-fpch-preprocess) and ignore what a PCH legitimately changes (sloppiness).
# Paths relative to the source root let a fresh clone (CI) hit the same cache.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env
      CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
      CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1 ${CCACHE_PROGRAM})
  string(APPEND CMAKE_CXX_FLAGS " -fpch-preprocess")
endif()

# TBP_TORCH_FREE_ONLY: configure and build only the libraries that need no LibTorch (Status and
# .npy, graph configs, geometry's rigid maths, the nuScenes reader, the synthetic world, the
# labels, the metrics) with their tests; LibTorch is not even looked for. The sanitizer smoke
# and the fuzz targets build this way (scripts/sanitize.sh, scripts/fuzz.sh).
option(TBP_TORCH_FREE_ONLY "Build only the parts that need no LibTorch" OFF)
# TBP_SANITIZE: a -fsanitize= list for every target, e.g. address,undefined or thread.
set(TBP_SANITIZE "" CACHE STRING "Sanitizers for every target (-fsanitize=...)")
if(TBP_SANITIZE)
  add_compile_options(-fsanitize=${TBP_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TBP_SANITIZE})
endif()
# TBP_FUZZ: libFuzzer targets (fuzz/), with clang; every library gets coverage instrumentation.
option(TBP_FUZZ "Build the libFuzzer targets of fuzz/ (needs clang and TBP_TORCH_FREE_ONLY)" OFF)
if(TBP_FUZZ)
  if(NOT TBP_TORCH_FREE_ONLY OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TBP_FUZZ needs -DTBP_TORCH_FREE_ONLY=ON and clang (scripts/fuzz.sh sets both)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# TBP_CUDA: the CUDA configuration (cmake/TbpCuda.cmake, docs/gpu.md), built into build-cuda/ by
# `bash scripts/build.sh --cuda`; the default stays Debian's CPU LibTorch 1.13.
option(TBP_CUDA "Build against LibTorch 2.11 with CUDA 13 (scripts/setup.sh --cuda)" OFF)
if(TBP_CUDA)
  if(TBP_TORCH_FREE_ONLY)
    message(FATAL_ERROR "TBP_CUDA and TBP_TORCH_FREE_ONLY exclude each other")
  endif()
  include(cmake/TbpCuda.cmake)
  tbp_cuda_before_torch()
endif()

if(NOT TBP_TORCH_FREE_ONLY)
  find_package(Torch REQUIRED)
  # LibTorch is built with OpenMP: at::parallel_for is a header template that runs in parallel
  # only in translation units compiled with -fopenmp (without it, it silently runs the whole
  # range on the calling thread). Every target gets the flag, so the shared precompiled header
  # agrees with every translation unit.
  find_package(OpenMP REQUIRED COMPONENTS CXX)
  add_compile_options(${OpenMP_CXX_FLAGS})
  link_libraries(OpenMP::OpenMP_CXX)
  if(TBP_CUDA)
    tbp_cuda_after_torch()
  endif()
  find_package(TBB REQUIRED)
  find_package(benchmark REQUIRED)
endif()
find_package(Protobuf REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 QUIET)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)

include(cmake/TbpHelpers.cmake)
if(NOT TBP_CUDA)
  function(tbp_cuda_check_sources)  # only the CUDA configuration compiles the check
  endfunction()
endif()

# The plugin ABI version: bump whenever core/node.h, core/contract.h, core/packet.h,
# core/registry.h or core/plugin_api.h change in a way that breaks already-built plugins.
# 3: typed tensor ports (PortSpec.tensors, NodeContract's binding).
# 4: the model's modules in tbp::model (were tbp::stages), the images' in tbp::images,
#    OptionsPrototype/MaxConcurrency gone from NodeContract, NodeConfig.type.
# 5: NodeContract::UploadsInput (a member more), the run's device in RunParams (docs/gpu.md).
set(TBP_PLUGIN_ABI_VERSION 5)

# The tree spells the model's names tbp::model:: only; the old tbp::stages:: spelling
# (model/names/model_namespace.h) is for plugins built against the installed package.
add_compile_definitions(TBP_WITHOUT_OLD_STAGES_NAMES)
if(TBP_CUDA)
  set(TBP_BUILD_DEVICES "CPU, CUDA ${CUDAToolkit_VERSION} (sm_${CMAKE_CUDA_ARCHITECTURES})")
else()
  set(TBP_BUILD_DEVICES "CPU")
endif()
configure_file(cmake/build_config.h.in ${CMAKE_BINARY_DIR}/gen/tbp_build_config.h @ONLY)

# Without LibTorch, the parts below that need it (model/, stages/ and up) are left out, and
# the folders that mix both configure only their torch-free libraries.
add_subdirectory(core)
add_subdirectory(geometry)
if(NOT TBP_TORCH_FREE_ONLY)
  add_subdirectory(model)
endif()
add_subdirectory(data)
add_subdirectory(eval)
if(NOT TBP_TORCH_FREE_ONLY)
  add_subdirectory(stages)
  add_subdirectory(train)
  add_subdirectory(plugins)
  add_subdirectory(apps)
  add_subdirectory(bench)
endif()

if(TBP_CUDA)
  tbp_add_cuda_compile_check()
endif()

enable_testing()
add_subdirectory(tests)
if(TBP_FUZZ)
  add_subdirectory(fuzz)
endif()

if(NOT TBP_TORCH_FREE_ONLY)
  include(cmake/TbpInstall.cmake)
endif()
