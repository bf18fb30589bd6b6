# The temporal buffer: window rule against recomputation, resets, POSESYNC through the
# runtime, WARP against hand-worked cell positions.
add_executable(tbp_buffer_tests frame_window_test.cc temporal_buffer_node_test.cc)
target_include_directories(tbp_buffer_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_buffer_tests PRIVATE tbp_demo_nodes tbp_stages tbp_core GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_buffer_tests)
gtest_discover_tests(tbp_buffer_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
