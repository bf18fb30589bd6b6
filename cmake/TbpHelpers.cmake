# Helpers shared by every target: the torch precompiled header, proto generation,
# and plugin libraries.

# --- precompiled header ---------------------------------------------------------------
# One PCH with <torch/torch.h> and the other heavy headers, built once and reused by every
# target (a LibTorch translation unit costs 30-40 s without it).
if(NOT TBP_TORCH_FREE_ONLY)
  add_library(tbp_pch OBJECT ${CMAKE_SOURCE_DIR}/cmake/pch_anchor.cc)
  target_link_libraries(tbp_pch PUBLIC torch TBB::tbb protobuf::libprotobuf)
  target_include_directories(tbp_pch PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
  target_precompile_headers(tbp_pch PRIVATE ${CMAKE_SOURCE_DIR}/cmake/tbp_pch.h)
endif()

function(tbp_use_pch target)
  target_precompile_headers(${target} REUSE_FROM tbp_pch)
endfunction()

# --- protobuf ---------------------------------------------------------------------------
# tbp_generate_protos(<out_var> <proto files...>): generates .pb.cc/.pb.h under
# ${CMAKE_BINARY_DIR}/gen with the repository root as the import root, so that
# `import "proto/tensor.proto"` and `#include "proto/tensor.pb.h"` read the same.
function(tbp_generate_protos out_var)
  set(sources)
  foreach(proto ${ARGN})
    get_filename_component(abs ${proto} ABSOLUTE)
    file(RELATIVE_PATH rel ${CMAKE_SOURCE_DIR} ${abs})
    string(REGEX REPLACE "\\.proto$" "" stem ${rel})
    set(cc ${CMAKE_BINARY_DIR}/gen/${stem}.pb.cc)
    set(h ${CMAKE_BINARY_DIR}/gen/${stem}.pb.h)
    add_custom_command(
      OUTPUT ${cc} ${h}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/gen
      COMMAND protobuf::protoc --proto_path=${CMAKE_SOURCE_DIR}
              --cpp_out=${CMAKE_BINARY_DIR}/gen ${abs}
      DEPENDS ${abs} protobuf::protoc
      COMMENT "protoc ${rel}"
      VERBATIM)
    list(APPEND sources ${cc})
  endforeach()
  set(${out_var} ${sources} PARENT_SCOPE)
endfunction()

# --- plugins ---------------------------------------------------------------------------
# tbp_add_plugin: the one plugin function (cmake/TbpPlugin.cmake), also the installed
# package's. In the tree a plugin links the engine and every node library.
set(TBP_PLUGIN_LINK tbp_stages tbp_core)
set(TBP_PLUGIN_IMPORT_DIRS "")
include(${CMAKE_CURRENT_LIST_DIR}/TbpPlugin.cmake)
