# Tests of the output heads and the HD-map head: shapes, parameter count and names, hand-set
# weights, time folding, and the two nodes driven directly.
add_executable(tbp_heads_tests
  bev_decoder_test.cc
  map_head_test.cc
  heads_nodes_test.cc)
target_include_directories(tbp_heads_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_heads_tests PRIVATE tbp_heads tbp_stages GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_heads_tests)
gtest_discover_tests(tbp_heads_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
