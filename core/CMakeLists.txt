# The messages of proto/ are generated here: CMake attaches a generated file's rule to
# the directory whose target uses it.
tbp_generate_protos(TBP_CORE_PROTO_SOURCES
  ${CMAKE_SOURCE_DIR}/proto/tensor.proto ${CMAKE_SOURCE_DIR}/proto/frame.proto
  ${CMAKE_SOURCE_DIR}/proto/packet.proto ${CMAKE_SOURCE_DIR}/proto/graph.proto
  ${CMAKE_SOURCE_DIR}/proto/profile.proto ${CMAKE_SOURCE_DIR}/proto/model_options.proto)

# libtbp_util: what torch-free libraries (dataset reader, synthetic world, labels, metrics)
# share with the engine: Status/StatusOr and .npy files. Kept apart so they build and test
# without LibTorch.
add_library(tbp_util SHARED status.cc npy.cc)
target_include_directories(tbp_util PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)

# libtbp_config: the messages of proto/, node contracts, the registries, the plugin loader
# and graph-config loading (parse, overlays, --set). Torch-free, so that sanitizer and fuzz
# builds of the config loader need no LibTorch; libtbp_core builds the engine on it. Shared
# for the same reason as libtbp_core: one registry and one descriptor pool per process.
add_library(tbp_config SHARED
  contract.cc
  port_types.cc
  registry.cc
  plugin_loader.cc
  graph_config.cc
  node_lookup.cc
  tensor_proto_checks.cc
  ${TBP_CORE_PROTO_SOURCES})
target_include_directories(tbp_config PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_config PUBLIC tbp_util protobuf::libprotobuf PRIVATE ${CMAKE_DL_LIBS})

if(TBP_TORCH_FREE_ONLY)
  add_subdirectory(distributed)  # its launcher environment (tbp_launch) is torch-free
  return()
endif()

# libtbp_core: the engine. Shared so that plugins and the host share one registry, one
# protobuf descriptor pool and one copy of every type they exchange.
add_library(tbp_core SHARED
  packet.cc
  input_tensor.cc
  tensor_codec.cc
  node.cc
  graph_builder.cc
  device.cc
  device_transfer.cc
  port_type_check.cc
  graph_runtime.cc
  flow_wiring.cc
  emitted_packets.cc
  sample_completion.cc
  part_collector.cc
  profiler.cc
  torch_guard.cc
  blas_threads.cc
  caching_cpu_allocator.cc
  npy_tensor.cc
  run_outputs.cc
  run_journal.cc
  shard_outputs.cc)
target_include_directories(tbp_core PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_core PUBLIC tbp_config tbp_util torch TBB::tbb protobuf::libprotobuf
                      PRIVATE nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
tbp_use_pch(tbp_core)
add_subdirectory(distributed)
# What CI compiles of the CUDA configuration (cmake/TbpCuda.cmake).
tbp_cuda_check_sources(device.cc device_transfer.cc caching_cpu_allocator.cc torch_guard.cc)
