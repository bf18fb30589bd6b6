# Tests of the synthetic world generator (torch-free; builds without LibTorch).
add_executable(tbp_synthetic_tests
  geometry_test.cc
  projection_test.cc
  visibility_test.cc
  dataset_test.cc)
target_link_libraries(tbp_synthetic_tests PRIVATE tbp_synthetic GTest::gtest GTest::gtest_main)
gtest_discover_tests(tbp_synthetic_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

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
