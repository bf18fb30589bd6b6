# Deformable attention: reference vs fused vs naive loop, gradients, finite differences; the
# CUDA kernels' per-thread bodies (ms_deform_attn_math.h) run on the CPU against the reference.
add_executable(tbp_attention_tests deformable_attention_test.cc ms_deform_attn_math_test.cc)
target_include_directories(tbp_attention_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_attention_tests PRIVATE tbp_attention GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_attention_tests)
gtest_discover_tests(tbp_attention_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)
