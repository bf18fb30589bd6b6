add_executable(tbp
  tbp/main.cc
  tbp/list_command.cc
  tbp/run_command.cc
  tbp/graph_flags.cc
  tbp/check_command.cc
  tbp/generate_command.cc
  tbp/labels_command.cc
  tbp/init_checkpoint_command.cc
  tbp/metrics_command.cc
  tbp/visualize_command.cc
  tbp/eval_command.cc
  tbp/train_command.cc
  tbp/ablate_command.cc
  tbp/ablation_setup.cc
  tbp/ablation_table.cc
  tbp/bench_command.cc
  tbp/training_job.cc
  tbp/progress.cc
  tbp/interrupt.cc
  tbp/ranks.cc
  tbp/shard_merge.cc
  tbp/evaluation_graph.cc)
target_include_directories(tbp PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp PRIVATE nlohmann_json::nlohmann_json tbp_distributed tbp_train tbp_stages tbp_label_tensors tbp_nuscenes tbp_synthetic tbp_core)
tbp_use_pch(tbp)
# Evaluation libraries (eval/metrics, eval/visualize) used by their commands.
foreach(lib tbp_tensor_metrics tbp_visualize)
  if(TARGET ${lib})
    target_link_libraries(tbp PRIVATE ${lib})
  endif()
endforeach()

# tbp_temporal_conformance: the TemporalModel contract as a program a plugin's author runs on
# their plugin (--plugin libX.so); installed with tbp, and the suite tests/temporal runs on the
# shipped temporal plugins.
add_executable(tbp_temporal_conformance temporal_conformance/temporal_conformance.cc)
target_include_directories(tbp_temporal_conformance PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_temporal_conformance PRIVATE tbp_stages tbp_core GTest::gtest)
tbp_use_pch(tbp_temporal_conformance)
