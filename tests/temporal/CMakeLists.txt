# The conformance suite every TemporalModel implementation (built-in or plugin) must pass.
add_executable(tbp_temporal_conformance_tests conformance_test.cc)
target_include_directories(tbp_temporal_conformance_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_temporal_conformance_tests PRIVATE tbp_stages tbp_core GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_temporal_conformance_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib")
tbp_use_pch(tbp_temporal_conformance_tests)
add_dependencies(tbp_temporal_conformance_tests tbp_temporal_identity tbp_temporal_stpt tbp_temporal_gru
                 tbp_temporal_conv3d)
gtest_discover_tests(tbp_temporal_conformance_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

# The ablation overlays through the tool.
add_test(NAME tbp_temporal_ablation_configs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ablation_configs_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/ablation_configs_test)
set_tests_properties(tbp_temporal_ablation_configs PROPERTIES TIMEOUT 600)
