# The TBP-Former graphs end to end through the tool (outputs, checkpoints, paper shapes,
# Warp mode), and the model-part / checkpoint library.
add_test(NAME tbp_former_run COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tbp_former_run_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/tbp_former_run_test)
set_tests_properties(tbp_former_run PROPERTIES TIMEOUT 600)

add_executable(tbp_model_tests checkpoint_test.cc)
target_include_directories(tbp_model_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_model_tests PRIVATE tbp_stages tbp_model GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_model_tests)
gtest_discover_tests(tbp_model_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
