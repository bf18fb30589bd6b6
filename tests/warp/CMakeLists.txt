# Tests of the 'Warp' ablation's lift-splat encoder: hand-worked frustum, naive-loop
# reference, dropping, gradients, and LiftSplatNode on a hand-built frame packet.
add_executable(tbp_warp_tests lift_splat_test.cc)
target_include_directories(tbp_warp_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_warp_tests PRIVATE tbp_lift_splat tbp_stages GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_warp_tests)
gtest_discover_tests(tbp_warp_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)
