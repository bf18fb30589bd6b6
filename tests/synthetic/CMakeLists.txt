# Tests of the synthetic world generator (torch-free; builds without LibTorch).
add_executable(tbp_synthetic_tests
  geometry_test.cc
  projection_test.cc
  visibility_test.cc
  dataset_test.cc)
target_link_libraries(tbp_synthetic_tests PRIVATE tbp_synthetic GTest::gtest GTest::gtest_main)
gtest_discover_tests(tbp_synthetic_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

# apps/tbp/generate_command.cc and check_command.cc compiled into a LibTorch-free stand-in of
# `tbp` with only those two subcommands; sweeps_test.cc, tests/nuscenes' check_command_test.cc
# and tbp_large_table run it.
add_executable(tbp_synthetic_tool tool_main.cc ${CMAKE_SOURCE_DIR}/apps/tbp/generate_command.cc
                                  ${CMAKE_SOURCE_DIR}/apps/tbp/check_command.cc ${CMAKE_SOURCE_DIR}/apps/tbp/progress.cc)
target_include_directories(tbp_synthetic_tool PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_synthetic_tool PRIVATE tbp_synthetic tbp_nuscenes)
if(TARGET CLI11::CLI11)
  target_link_libraries(tbp_synthetic_tool PRIVATE CLI11::CLI11)
endif()

# Worlds generated with and without sweeps, read back by the checker, the reader and the
# torch-free labels: the sweeps are there, and the key frames and labels are the same.
add_executable(tbp_sweeps_tests sweeps_test.cc)
target_include_directories(tbp_sweeps_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_sweeps_tests PRIVATE tbp_synthetic tbp_nuscenes tbp_labels GTest::gtest GTest::gtest_main)
add_dependencies(tbp_sweeps_tests tbp_synthetic_tool)
target_compile_definitions(tbp_sweeps_tests PRIVATE TBP_SYNTHETIC_TOOL="$<TARGET_FILE:tbp_synthetic_tool>")
gtest_discover_tests(tbp_sweeps_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

# A sample_data table grown to trainval's scale loads in bounded memory (large_table_test.py);
# 64 MB here, scripts/large_table.sh for 1 GB. Not under sanitizers, whose shadow memory is
# what they would measure.
if(NOT TBP_SANITIZE)
  add_test(NAME tbp_large_table COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/nuscenes/large_table_test.py
           --tool $<TARGET_FILE:tbp_synthetic_tool> --scratch ${CMAKE_BINARY_DIR}/large_table_test --megabytes 64
           --max-ratio 1.5)
  set_tests_properties(tbp_large_table PROPERTIES TIMEOUT 300)
endif()

if(TBP_TORCH_FREE_ONLY)
  return()
endif()

# The generated world read back by the checker, the reader and the label maker.
add_executable(tbp_generated_world_tests checker_accepts_test.cc)
target_include_directories(tbp_generated_world_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_generated_world_tests PRIVATE tbp_synthetic tbp_nuscenes tbp_label_tensors
                      GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_generated_world_tests)
gtest_discover_tests(tbp_generated_world_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)
