# torch.distributed: the launcher's variables, scene shards and manifest merges
# (no processes), then collectives and synchronised batch norm across real rank processes,
# and `tbp train` / `tbp run` / `tbp eval` under torchrun.
add_executable(tbp_launch_tests launch_environment_test.cc shard_outputs_test.cc)
target_include_directories(tbp_launch_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_launch_tests PRIVATE tbp_launch tbp_core tbp_nuscenes nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
gtest_discover_tests(tbp_launch_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60)

# A rank's GPU under torchrun: the rule as a pure function (no GPU, no processes).
add_executable(tbp_rank_device_tests rank_device_test.cc)
target_include_directories(tbp_rank_device_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_rank_device_tests PRIVATE tbp_distributed GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_rank_device_tests)
gtest_discover_tests(tbp_rank_device_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60)

add_executable(tbp_collective_worker collective_worker.cc)
target_include_directories(tbp_collective_worker PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_collective_worker PRIVATE tbp_distributed)
tbp_use_pch(tbp_collective_worker)

add_executable(tbp_collectives_tests collectives_test.cc)
target_include_directories(tbp_collectives_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_collectives_tests PRIVATE tbp_distributed GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_collectives_tests PRIVATE TBP_COLLECTIVE_WORKER="$<TARGET_FILE:tbp_collective_worker>")
add_dependencies(tbp_collectives_tests tbp_collective_worker)
tbp_use_pch(tbp_collectives_tests)
gtest_discover_tests(tbp_collectives_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

add_test(NAME tbp_distributed_train COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/distributed_train_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/distributed_train_test)
set_tests_properties(tbp_distributed_train PROPERTIES TIMEOUT 900)

add_test(NAME tbp_sharded_run COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sharded_run_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/sharded_run_test)
set_tests_properties(tbp_sharded_run PROPERTIES TIMEOUT 900)
