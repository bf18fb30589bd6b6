add_executable(tbp_metrics_tests bev_metrics_test.cc)
target_include_directories(tbp_metrics_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_metrics_tests PRIVATE tbp_tensor_metrics nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_metrics_tests)
gtest_discover_tests(tbp_metrics_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)

# `tbp metrics` end to end on .npy folders written by numpy.
add_test(NAME tbp_metrics_command COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/metrics_command_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_BINARY_DIR}/metrics_command_test)
set_tests_properties(tbp_metrics_command PROPERTIES TIMEOUT 120)
