# Tests of the MotionNet-style temporal model (plugins/temporal_conv3d): the STPN blocks
# against hand-worked values, the whole model, and the plugin through the registry.
add_executable(tbp_conv3d_tests
  stpn_test.cc
  conv3d_model_test.cc)
target_include_directories(tbp_conv3d_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_conv3d_tests PRIVATE tbp_conv3d_model tbp_core GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_conv3d_tests PRIVATE TBP_TEST_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib")
tbp_use_pch(tbp_conv3d_tests)
add_dependencies(tbp_conv3d_tests tbp_temporal_conv3d)
gtest_discover_tests(tbp_conv3d_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
