# Tests of the pictures: BEV rendering read back from PNG, the sample layout, the video
# round trip, and `tbp visualize` end to end on a generated world.
add_executable(tbp_visualize_tests bev_render_test.cc compose_test.cc scene_video_test.cc)
target_include_directories(tbp_visualize_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_visualize_tests PRIVATE tbp_visualize GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_visualize_tests)
gtest_discover_tests(tbp_visualize_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)

add_test(NAME tbp_visualize_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/visualize_cli_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_BINARY_DIR}/visualize_cli_test)
set_tests_properties(tbp_visualize_cli PROPERTIES TIMEOUT 120)
