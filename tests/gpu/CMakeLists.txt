# The GPU suites (added by tests/CMakeLists.txt in the CUDA configuration only): every model part
# at the tiny sizes, and the deformable attention's CUDA kernel, on a CUDA device against the
# CPU. They need a visible GPU and fail without one (they never skip), so they run on the GPU
# machines, not on the CPU build machines that also build this configuration.
add_executable(tbp_gpu_tests model_parts_gpu_test.cc deformable_attention_gpu_test.cc)
target_include_directories(tbp_gpu_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_gpu_tests PRIVATE tbp_backbone tbp_posesync tbp_lift_splat tbp_heads tbp_attention
                      tbp_stpt_model tbp_gru_model tbp_conv3d_model GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_gpu_tests)
gtest_discover_tests(tbp_gpu_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                     PROPERTIES TIMEOUT 600 LABELS gpu)
