# libtbp_synthetic: the synthetic nuScenes-format world generator (`tbp generate`).
# Torch-free: Eigen for geometry, OpenCV for rendering and image files, nlohmann-json tables.
add_library(tbp_synthetic SHARED
  rng.cc
  tokens.cc
  geometry.cc
  polyline.cc
  road_network.cc
  route.cc
  agents.cc
  traffic_sim.cc
  camera_rig.cc
  ground_shader.cc
  renderer.cc
  visibility.cc
  lidar.cc
  map_writer.cc
  splits.cc
  sweeps.cc
  tables.cc
  location.cc
  scene_records.cc
  scene_writer.cc
  generator.cc)
target_link_libraries(tbp_synthetic PUBLIC tbp_util nlohmann_json::nlohmann_json Eigen3::Eigen
                      ${OpenCV_LIBS})
