# What builds and runs without LibTorch (docs/layout.md, rule 3). No precompiled header here:
# the shared one is LibTorch's.
add_executable(tbp_torch_free_tests torch_free_test.cc)
target_include_directories(tbp_torch_free_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_torch_free_tests PRIVATE tbp_config tbp_metrics tbp_labels GTest::gtest GTest::gtest_main)
gtest_discover_tests(tbp_torch_free_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60)

add_test(NAME tbp_torch_free_link
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/torch_free_link_test.sh $<TARGET_FILE:tbp_torch_free_tests>
                 $<TARGET_FILE:tbp_util> $<TARGET_FILE:tbp_config> $<TARGET_FILE:tbp_metrics>
                 $<TARGET_FILE:tbp_labels> $<TARGET_FILE:tbp_nuscenes> $<TARGET_FILE:tbp_synthetic>
                 $<TARGET_FILE:tbp_image_files>)
