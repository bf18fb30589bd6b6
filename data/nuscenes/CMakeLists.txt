# libtbp_nuscenes: the nuScenes reader (Database, splits, windows) and the format checker
# behind `tbp check`. Torch-free on purpose: it builds and tests in seconds, and the
# generator, label maker and dataset source node all link it.
add_library(tbp_nuscenes SHARED
  string_pool.cc
  tables.cc
  problem.cc
  json_reader.cc
  record_reader.cc
  table_loader.cc
  table_index.cc
  key_frames.cc
  consistency_checks.cc
  file_checks.cc
  image_checks.cc
  checker.cc
  pose.cc
  database.cc
  splits.cc
  windows.cc
  shards.cc)
target_link_libraries(tbp_nuscenes PUBLIC tbp_util tbp_rigid nlohmann_json::nlohmann_json Eigen3::Eigen
                      PRIVATE tbp_image_files)
