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

find_package(Torch REQUIRED)
# LibTorch is built with OpenMP: at::parallel_for is a header template that runs in parallel
# only in translation units compiled with -fopenmp (without it, it silently runs the whole
# range on the calling thread). Every target gets the flag, so the shared precompiled header
# agrees with every translation unit.
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_compile_options(${OpenMP_CXX_FLAGS})
link_libraries(OpenMP::OpenMP_CXX)
find_package(TBB REQUIRED)
find_package(Protobuf REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 QUIET)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)

include(cmake/TbpHelpers.cmake)

# The plugin ABI version: bump whenever core/node.h, core/packet.h, core/registry.h or
# core/plugin_api.h change in a way that breaks already-built plugins.
set(TBP_PLUGIN_ABI_VERSION 1)
configure_file(cmake/build_config.h.in ${CMAKE_BINARY_DIR}/gen/tbp_build_config.h @ONLY)

add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(model)
add_subdirectory(data)
add_subdirectory(eval)
add_subdirectory(stages)
add_subdirectory(train)
add_subdirectory(plugins)
add_subdirectory(apps)
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)

include(cmake/TbpInstall.cmake)
