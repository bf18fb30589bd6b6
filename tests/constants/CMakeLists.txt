# The constants of FIERY's protocol, of the paper's architecture and of the training protocol,
# each pinned at its default and at every level it takes (docs/testing.md).
add_executable(tbp_constants_tests protocol_constants_test.cc architecture_constants_test.cc training_constants_test.cc)
target_include_directories(tbp_constants_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_constants_tests PRIVATE tbp_train tbp_stpt_model tbp_postprocess tbp_tensor_metrics
                      GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_constants_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib"
                           TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
tbp_use_pch(tbp_constants_tests)
add_dependencies(tbp_constants_tests tbp_temporal_stpt)
gtest_discover_tests(tbp_constants_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
