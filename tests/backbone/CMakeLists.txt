# Tests of the ResNet + FPN backbone: torchvision parity (runs /usr/bin/python3), load
# errors, shapes.
add_executable(tbp_backbone_tests
  backbone_test.cc
  tiny_backbone_test.cc)
target_include_directories(tbp_backbone_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_backbone_tests PRIVATE tbp_backbone GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_backbone_tests)
gtest_discover_tests(tbp_backbone_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)
