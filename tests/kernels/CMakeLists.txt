# The inference kernels (model/kernels) against LibTorch and the naive deformable attention.
add_executable(tbp_kernels_tests kernels_test.cc)
target_include_directories(tbp_kernels_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_kernels_tests PRIVATE tbp_kernels tbp_attention GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_kernels_tests)
gtest_discover_tests(tbp_kernels_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
