# Benchmarks (Google Benchmark). Targets are ratios measured in one run, never timed tests.
add_executable(tbp_bench_graph graph_overhead_bench.cc)
target_include_directories(tbp_bench_graph PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_graph PRIVATE tbp_demo_nodes tbp_stages tbp_core benchmark::benchmark)
tbp_use_pch(tbp_bench_graph)

# nuScenes metadata load time and memory, extrapolated to trainval (torch-free).
add_executable(tbp_bench_nuscenes_load nuscenes_load_bench.cc)
target_include_directories(tbp_bench_nuscenes_load PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_nuscenes_load PRIVATE tbp_nuscenes tbp_synthetic)

# The tiny PoseSync + STPT training hot spots against their previous forms (ratios).
add_executable(tbp_bench_training_hotspots training_hotspots_bench.cc)
target_include_directories(tbp_bench_training_hotspots PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_training_hotspots PRIVATE tbp_stpt_model tbp_posesync benchmark::benchmark)
tbp_use_pch(tbp_bench_training_hotspots)

# The paper-size TBP-Former on this machine (tbp bench --only paper): machine rates, the paper
# graph through `tbp run`, the model parts at full size, deformable attention, the backbone
# against torchvision; exits non-zero when a target is missed.
add_executable(tbp_bench_paper
  paper_bench.cc
  paper/child_process.cc
  paper/graph_run.cc
  paper/machine_rates.cc
  paper/mac_counter.cc
  paper/part_checks.cc)
target_include_directories(tbp_bench_paper PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(tbp_bench_paper PRIVATE TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(tbp_bench_paper PRIVATE tbp_stages tbp_model tbp_heads tbp_backbone tbp_posesync tbp_options
                      tbp_stpt_model tbp_kernels tbp_attention tbp_core nlohmann_json::nlohmann_json)
tbp_use_pch(tbp_bench_paper)
add_dependencies(tbp_bench_paper tbp tbp_temporal_stpt)

# Memory over a long run (tbp bench --only memory): the tiny graph over 1000 generated samples,
# RSS every 100; fails when the last is more than 5% above the one at 200.
add_executable(tbp_bench_memory memory_bench.cc)
target_include_directories(tbp_bench_memory PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(tbp_bench_memory PRIVATE TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(tbp_bench_memory PRIVATE tbp_stages tbp_synthetic tbp_core)
tbp_use_pch(tbp_bench_memory)
add_dependencies(tbp_bench_memory tbp_temporal_stpt)

# Data-parallel training (tbp bench --only scaling; numbers, no targets): gradient bytes of the
# tiny and paper models, Gloo all-reduce between 2 local ranks, tiny training 1 process x 2
# threads against 2 ranks x 1 thread, the paper model extrapolated to N machines.
add_executable(tbp_bench_scaling scaling_bench.cc)
target_include_directories(tbp_bench_scaling PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(tbp_bench_scaling PRIVATE TBP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(tbp_bench_scaling PRIVATE tbp_train tbp_distributed tbp_core nlohmann_json::nlohmann_json)
tbp_use_pch(tbp_bench_scaling)
add_dependencies(tbp_bench_scaling tbp tbp_temporal_stpt)

# Deformable attention, reference against fused, forward + backward, paper-like sizes: the
# speed ratio (tbp bench --only deform_attn).
add_executable(tbp_bench_deform_attn deform_attn_bench.cc)
target_include_directories(tbp_bench_deform_attn PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_deform_attn PRIVATE tbp_attention benchmark::benchmark)
tbp_use_pch(tbp_bench_deform_attn)
