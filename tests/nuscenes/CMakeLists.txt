# Tests of libtbp_nuscenes (reader, splits, windows, checker) and of `tbp check`. They
# write their own tiny nuScenes roots (fixture.h), so they need no dataset.
# The tiny dataset writer, shared with the label and dataset-node tests.
add_library(tbp_nuscenes_fixture STATIC fixture.cc)
target_include_directories(tbp_nuscenes_fixture PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_nuscenes_fixture PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen GTest::gtest)

add_executable(tbp_nuscenes_tests
  pose_test.cc
  json_reader_test.cc
  database_test.cc
  splits_test.cc
  checker_test.cc
  check_command_test.cc)
target_include_directories(tbp_nuscenes_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_nuscenes_tests PRIVATE tbp_nuscenes tbp_nuscenes_fixture GTest::gtest GTest::gtest_main)

# check_command_test.cc runs `check` for its exit codes and output through the LibTorch-free
# stand-in of `tbp` that tests/synthetic builds (generate and check).
add_dependencies(tbp_nuscenes_tests tbp_synthetic_tool)
target_compile_definitions(tbp_nuscenes_tests PRIVATE TBP_CHECK_TOOL="$<TARGET_FILE:tbp_synthetic_tool>")

gtest_discover_tests(tbp_nuscenes_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
