# Benchmarks (Google Benchmark). Targets are ratios measured in one run, never timed tests.
add_executable(tbp_bench_graph graph_overhead_bench.cc)
target_include_directories(tbp_bench_graph PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(tbp_bench_graph PRIVATE tbp_stages tbp_core benchmark::benchmark)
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
