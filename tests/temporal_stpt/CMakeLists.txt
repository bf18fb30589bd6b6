# Tests of the STPT temporal model (plugins/temporal_stpt): Swin window attention against a
# naive masked attention, padding, relative position bias, STPT shapes, map prior, gradients,
# and the plugin loaded through the registry.
add_executable(tbp_stpt_tests
  swin_test.cc
  swin_inference_test.cc
  stpt_test.cc
  plugin_test.cc)
target_include_directories(tbp_stpt_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_stpt_tests PRIVATE tbp_stpt_model GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_stpt_tests PRIVATE TBP_STPT_PLUGIN="$<TARGET_FILE:tbp_temporal_stpt>")
add_dependencies(tbp_stpt_tests tbp_temporal_stpt)
tbp_use_pch(tbp_stpt_tests)
gtest_discover_tests(tbp_stpt_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
