# Tests of the instance post-processing: the Hungarian against brute force, per-frame
# extraction (TC12, TC12b, cap, thresholds, ties, relabelling), temporal consistency (TC13
# and FIERY's quirks), the whole Postprocess and PostprocessNode on hand-built cases, and the
# flow-warped future instances.
add_executable(tbp_postprocess_tests
  hungarian_test.cc
  instance_extract_test.cc
  temporal_consistency_test.cc
  flow_warp_instances_test.cc
  postprocess_node_test.cc)
target_include_directories(tbp_postprocess_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_postprocess_tests PRIVATE tbp_postprocess tbp_stages GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_postprocess_tests)
gtest_discover_tests(tbp_postprocess_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
