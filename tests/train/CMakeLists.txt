# The trainer: losses on hand-built tensors, the trainer on a generated world, and
# `tbp train` / `tbp ablate` end to end.
add_executable(tbp_losses_tests losses_test.cc)
target_include_directories(tbp_losses_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_losses_tests PRIVATE tbp_train GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_losses_tests)
gtest_discover_tests(tbp_losses_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)

# The trainer's archives as host tensors (train/host_archive.h), on the CPU.
add_executable(tbp_host_archive_tests host_archive_test.cc)
target_include_directories(tbp_host_archive_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_host_archive_tests PRIVATE tbp_train GTest::gtest GTest::gtest_main)
tbp_use_pch(tbp_host_archive_tests)
gtest_discover_tests(tbp_host_archive_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 120)

add_executable(tbp_trainer_tests trainer_test.cc)
target_include_directories(tbp_trainer_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_trainer_tests PRIVATE tbp_train tbp_synthetic nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_trainer_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib" TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
tbp_use_pch(tbp_trainer_tests)
add_dependencies(tbp_trainer_tests tbp_temporal_identity tbp_temporal_stpt)
gtest_discover_tests(tbp_trainer_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)

# The model path: a node with weights inserted into a graph trains, saves and runs alike.
add_executable(tbp_model_path_tests model_path_test.cc)
target_include_directories(tbp_model_path_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_model_path_tests PRIVATE tbp_train tbp_synthetic GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_model_path_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib" TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
tbp_use_pch(tbp_model_path_tests)
add_dependencies(tbp_model_path_tests tbp_temporal_identity tbp_temporal_stpt)
gtest_discover_tests(tbp_model_path_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

add_test(NAME tbp_train_command COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/train_command_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/train_command_test)
set_tests_properties(tbp_train_command PROPERTIES TIMEOUT 900)

# Every base graph x ablation overlay pair: the whole model built, one seeded forward at a reduced
# grid and image size, the heads' shapes (one ctest entry per pair).
add_executable(tbp_ablation_pairs_tests ablation_pairs_test.cc)
target_include_directories(tbp_ablation_pairs_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_ablation_pairs_tests PRIVATE tbp_train tbp_synthetic tbp_stpt_model GTest::gtest GTest::gtest_main)
target_compile_definitions(tbp_ablation_pairs_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib"
                           TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
tbp_use_pch(tbp_ablation_pairs_tests)
# Every shipped temporal model: the pairs are every config with every ablation overlay.
get_property(temporal_plugins GLOBAL PROPERTY TBP_TEMPORAL_PLUGINS)
foreach(name ${temporal_plugins})
  add_dependencies(tbp_ablation_pairs_tests tbp_temporal_${name})
endforeach()
gtest_discover_tests(tbp_ablation_pairs_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300)

# On a GPU: the CUDA configuration only, labelled gpu (`ctest -LE gpu` leaves them out where
# there is none). A seeded model's losses on cuda, checkpoints and train_state.pt across devices.
if(TBP_CUDA)
  add_executable(tbp_cuda_training_tests cuda_training_test.cc)
  target_include_directories(tbp_cuda_training_tests PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_libraries(tbp_cuda_training_tests PRIVATE tbp_train tbp_synthetic GTest::gtest GTest::gtest_main)
  target_compile_definitions(tbp_cuda_training_tests PRIVATE TBP_PLUGIN_DIR="${CMAKE_BINARY_DIR}/lib"
                             TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  tbp_use_pch(tbp_cuda_training_tests)
  add_dependencies(tbp_cuda_training_tests tbp_temporal_identity)
  gtest_discover_tests(tbp_cuda_training_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
                       PROPERTIES TIMEOUT 600 LABELS gpu)
endif()
