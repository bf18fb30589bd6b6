# Tests of the GRU temporal model (plugins/temporal_gru): the FIERY temporal block against
# naive computations (causal conv, causal pooling, causality), the spatial GRU on hand-set
# weights, the whole model's shapes / semantics / gradients, and the plugin through the loader.
add_executable(tbp_gru_tests
  fiery_temporal_test.cc
  spatial_gru_test.cc
  gru_temporal_net_test.cc)
target_include_directories(tbp_gru_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_gru_tests PRIVATE tbp_gru_model GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_gru_tests PRIVATE TBP_GRU_PLUGIN_PATH="$<TARGET_FILE:tbp_temporal_gru>")
add_dependencies(tbp_gru_tests tbp_temporal_gru)
tbp_use_pch(tbp_gru_tests)
gtest_discover_tests(tbp_gru_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
