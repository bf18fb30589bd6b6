# tbp_add_plugin(<target> SOURCES ... [PROTOS ...] [LIBS ...]): a MODULE library lib<target>.so
# that core/plugin_loader loads at run time: node types, temporal models, model parts. The one
# plugin function, used by this tree (included from cmake/TbpHelpers.cmake) and by the
# installed package (included from tbpConfig.cmake), which differ only in what they set first:
#
#   TBP_PLUGIN_LINK         what every plugin links: tbp_core tbp_stages in the tree, tbp::core
#                           from the package (a plugin that needs more names it in LIBS)
#   TBP_PLUGIN_IMPORT_DIRS  import roots for PROTOS besides the plugin's own folder: none in the
#                           tree (its protos import from the repository root), the installed
#                           include folder from the package (tbp's .proto files are there)
#
# PROTOS are generated beside the plugin's build (import root: the plugin's source folder, so
# `import "my_options.proto"` and `#include "my_options.pb.h"` read the same). Built with the
# compiler, flags and LibTorch of the host: -fopenmp, because at::parallel_for runs in parallel
# only where the calling file is compiled with it; the tree's precompiled header when there is one.
function(tbp_add_plugin target)
  cmake_parse_arguments(ARG "" "" "SOURCES;PROTOS;LIBS" ${ARGN})
  set(_generated)
  set(_imports)
  foreach(_dir ${TBP_PLUGIN_IMPORT_DIRS})
    list(APPEND _imports --proto_path=${_dir})
  endforeach()
  foreach(_proto ${ARG_PROTOS})
    get_filename_component(_abs ${_proto} ABSOLUTE)
    file(RELATIVE_PATH _rel ${CMAKE_CURRENT_SOURCE_DIR} ${_abs})
    string(REGEX REPLACE "\\.proto$" "" _stem ${_rel})
    set(_cc ${CMAKE_CURRENT_BINARY_DIR}/${_stem}.pb.cc)
    add_custom_command(OUTPUT ${_cc} ${CMAKE_CURRENT_BINARY_DIR}/${_stem}.pb.h
      COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} ${_imports}
              --cpp_out=${CMAKE_CURRENT_BINARY_DIR} ${_abs}
      DEPENDS ${_abs} protobuf::protoc
      COMMENT "protoc ${_rel}" VERBATIM)
    list(APPEND _generated ${_cc})
  endforeach()
  add_library(${target} MODULE ${ARG_SOURCES} ${_generated})
  set_target_properties(${target} PROPERTIES PREFIX "lib" CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
                                             CXX_EXTENSIONS OFF)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE ${TBP_PLUGIN_LINK} OpenMP::OpenMP_CXX ${ARG_LIBS})
  if(COMMAND tbp_use_pch)
    tbp_use_pch(${target})
  endif()
endfunction()

# The name of the first SDK, which built temporal plugins only: the same function.
function(tbp_add_temporal_plugin target)
  tbp_add_plugin(${target} ${ARGN})
endfunction()
