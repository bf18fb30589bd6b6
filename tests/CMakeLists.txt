include(GoogleTest)

# Without LibTorch (TBP_TORCH_FREE_ONLY): the suites of the torch-free parts only.
if(TBP_TORCH_FREE_ONLY)
  add_subdirectory(nuscenes)
  add_subdirectory(synthetic)
  add_subdirectory(torch_free)
  return()
endif()

# Engine tests. Test-only nodes (tests/core/test_nodes.cc) register in this binary.
add_executable(tbp_core_tests
  core/test_nodes.cc
  stages/nuscenes_source_test.cc
  stages/image_decode_test.cc
  core/graph_runtime_test.cc
  core/graph_config_test.cc
  core/device_test.cc
  core/placement_test.cc
  core/port_types_test.cc
  core/plugin_registry_test.cc
  core/tensor_codec_test.cc
  core/npy_test.cc
  core/run_journal_test.cc
  core/blas_threads_test.cc
  core/caching_cpu_allocator_test.cc
  stages/tensor_dump_test.cc
  stages/gather_node_test.cc)
target_include_directories(tbp_core_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_core_tests PRIVATE tbp_demo_nodes tbp_stages tbp_core tbp_nuscenes_fixture tbp_synthetic nlohmann_json::nlohmann_json
                      GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_core_tests PRIVATE TBP_TEST_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib")
tbp_use_pch(tbp_core_tests)
add_dependencies(tbp_core_tests tbp_test_plugin tbp_test_abi_mismatch_plugin
                 tbp_test_duplicate_node_plugin tbp_test_not_a_plugin)
gtest_discover_tests(tbp_core_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)

# The progress line of long commands (apps/tbp/progress.cc, compiled in).
add_executable(tbp_progress_tests apps/progress_test.cc ${CMAKE_SOURCE_DIR}/apps/tbp/progress.cc)
target_include_directories(tbp_progress_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_progress_tests PRIVATE tbp_core GTest::gtest GTest::gtest_main)
gtest_discover_tests(tbp_progress_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 60)

# The command-line tool end to end (tests/apps/cli_test.sh).
add_test(NAME tbp_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/cli_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/cli_test)
set_tests_properties(tbp_cli PROPERTIES TIMEOUT 600)
# SIGINT / SIGTERM during `tbp eval` (tests/apps/interrupt_test.sh).
add_test(NAME tbp_interrupt COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/interrupt_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/interrupt_test)
set_tests_properties(tbp_interrupt PROPERTIES TIMEOUT 300 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
# `tbp eval --resume` after SIGINT and SIGKILL equals an uninterrupted eval (tests/apps/resume_test.sh).
add_test(NAME tbp_resume COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/resume_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/resume_test)
set_tests_properties(tbp_resume PROPERTIES TIMEOUT 400 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
# A world with sweeps through check, labels and eval equals the world without (tests/apps/sweeps_eval_test.sh).
add_test(NAME tbp_sweeps_eval COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/sweeps_eval_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/sweeps_eval_test)
set_tests_properties(tbp_sweeps_eval PROPERTIES TIMEOUT 400 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
# A disk that fills up (ulimit -f): outputs fail cleanly (tests/apps/disk_full_test.sh).
add_test(NAME tbp_disk_full COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/disk_full_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/disk_full_test)
set_tests_properties(tbp_disk_full PROPERTIES TIMEOUT 300 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
# `tbp bench`: the real graph benchmark through the tool, and stand-in programs for failures.
add_test(NAME tbp_bench_command COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/bench_command_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_BINARY_DIR}/bench_command_test)
set_tests_properties(tbp_bench_command PROPERTIES TIMEOUT 300)

# Suites with their own CMakeLists: the nuScenes reader/checker, labels, synthetic world.
add_subdirectory(geometry)
add_subdirectory(nuscenes)
add_subdirectory(labels)
add_subdirectory(synthetic)
add_subdirectory(backbone)
add_subdirectory(kernels)
add_subdirectory(attention)
add_subdirectory(posesync)
add_subdirectory(model)
add_subdirectory(warp)
add_subdirectory(heads)
add_subdirectory(buffer)
add_subdirectory(temporal)
add_subdirectory(temporal_stpt)
add_subdirectory(temporal_gru)
add_subdirectory(temporal_conv3d)
add_subdirectory(metrics)
add_subdirectory(postprocess)
add_subdirectory(visualize)
add_subdirectory(evaluation)
add_subdirectory(torch_free)
add_subdirectory(hostile)
add_subdirectory(train)
add_subdirectory(distributed)
add_subdirectory(tools)
add_subdirectory(constants)
add_subdirectory(pinned)
# The model on a GPU against the CPU: CUDA configuration only, run on a GPU machine.
if(TBP_CUDA)
  add_subdirectory(gpu)
endif()

# The SDK: install into a scratch prefix, build examples/temporal_plugin against it, run it.
# The SDK is the default configuration's (docs/sdk.md); the CUDA configuration's install runs,
# but its package does not yet give out-of-tree plugins the wheel's LibTorch (docs/gpu.md).
if(NOT TBP_CUDA)
  add_test(NAME tbp_sdk COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sdk/sdk_test.sh
           ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/sdk_test)
  set_tests_properties(tbp_sdk PROPERTIES TIMEOUT 900)
  # A weighted node from outside the tree (examples/bev_node): installed, built, trained, evaluated.
  add_test(NAME tbp_sdk_bev_node COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sdk/bev_node_test.sh
           ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/sdk_bev_node_test)
  set_tests_properties(tbp_sdk_bev_node PROPERTIES TIMEOUT 900)
endif()
