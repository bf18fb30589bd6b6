# libFuzzer targets over the torch-free parsers (scripts/fuzz.sh builds and runs them):
#   tbp_fuzz_npy             the .npy reader
#   tbp_fuzz_graph_config    graph configs: parse, overlay, --set, options
#   tbp_fuzz_nuscenes_tables the nuScenes table loader and checker
#   tbp_fuzz_tensor_proto    serialised packets and tensors: the checks the tensor codec runs
#                            before it allocates (the codec itself needs LibTorch)
# Seed corpora are in fuzz/corpus/<target>/. Checkpoints are not fuzzed: they go through
# LibTorch's unpickler and are trusted input, like configs (docs/trust.md).
foreach(name npy graph_config nuscenes_tables tensor_proto)
  add_executable(tbp_fuzz_${name} ${name}_fuzz.cc)
  target_include_directories(tbp_fuzz_${name} PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_options(tbp_fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(tbp_fuzz_npy PRIVATE tbp_util)
target_link_libraries(tbp_fuzz_graph_config PRIVATE tbp_config)
target_link_libraries(tbp_fuzz_tensor_proto PRIVATE tbp_config)
target_link_libraries(tbp_fuzz_nuscenes_tables PRIVATE tbp_nuscenes tbp_synthetic)
