# The messages of proto/ are generated here: CMake attaches a generated file's rule to
# the directory whose target uses it.
tbp_generate_protos(TBP_CORE_PROTO_SOURCES
  ${CMAKE_SOURCE_DIR}/proto/tensor.proto ${CMAKE_SOURCE_DIR}/proto/frame.proto
  ${CMAKE_SOURCE_DIR}/proto/packet.proto ${CMAKE_SOURCE_DIR}/proto/graph.proto
  ${CMAKE_SOURCE_DIR}/proto/profile.proto ${CMAKE_SOURCE_DIR}/proto/model_options.proto)

# libtbp_util: what torch-free libraries (dataset reader, synthetic world) share with the
# engine: Status/StatusOr. Kept apart so they build and test without LibTorch.
add_library(tbp_util SHARED status.cc)
target_include_directories(tbp_util PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)

# libtbp_core: the engine. Shared so that plugins and the host share one registry, one
# protobuf descriptor pool and one copy of every type they exchange.
add_library(tbp_core SHARED
  packet.cc
  input_tensor.cc
  tensor_codec.cc
  contract.cc
  node.cc
  registry.cc
  plugin_loader.cc
  graph_config.cc
  graph_builder.cc
  graph_runtime.cc
  profiler.cc
  torch_guard.cc
  blas_threads.cc
  caching_cpu_allocator.cc
  npy.cc
  run_outputs.cc
  shard_outputs.cc
  ${TBP_CORE_PROTO_SOURCES})
target_include_directories(tbp_core PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/gen)
target_link_libraries(tbp_core PUBLIC tbp_util torch TBB::tbb protobuf::libprotobuf
                      PRIVATE nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
tbp_use_pch(tbp_core)
add_subdirectory(distributed)
