// Labels of a written nuScenes root (tests/nuscenes/fixture.h): a car whose global pose
// the fixture fixes lands on the pixel computed by hand from the present LIDAR_TOP pose.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <fstream>

#include "data/labels/dataset_labels.h"
#include "data/labels/ego_motion.h"
#include "data/labels/label_tensors.h"
#include "data/nuscenes/pose.h"
#include "data/nuscenes/splits.h"
#include "tests/nuscenes/fixture.h"

namespace tbp::labels {
namespace {

TEST(DatasetLabelsTest, FixtureCarLandsWhereTheHandComputationSays) {
  const std::string root = nuscenes::testing::FreshDir();
  nuscenes::testing::MakeFixture(8).Write(root);
  auto db = nuscenes::Database::Load(root, "v1.0-mini");
  ASSERT_TRUE(db.ok()) << db.status();
  const nuscenes::Row scene = (*db)->FindSceneByName("scene-0061");
  const nuscenes::Row present = (*db)->SceneSamples(scene)[2];
  auto window = nuscenes::WindowOf(**db, present);
  ASSERT_TRUE(window.ok()) << window.status();
  const auto frames = WindowFrames(**db, *window);
  ASSERT_EQ(frames.size(), 7u);
  // The car of scene 0 is in every frame, the pedestrian in frames 1-2.
  EXPECT_EQ(frames[2].boxes.size(), 2u);
  auto labels = BuildLabelTensors(frames, 2, LabelOptions{});
  ASSERT_TRUE(labels.ok()) << labels.status();
  // Present (key frame 2): LIDAR ego at (10, 4), yaw 0.2 + 0.06 (the fixture offsets each
  // channel's pose by 0.01 rad; LIDAR_TOP is channel 6). Car centre at global (20, 3).
  const double yaw = 0.26, dx = 10, dy = -1;
  const double x = std::cos(yaw) * dx + std::sin(yaw) * dy;   //  9.4068 m ahead
  const double y = -std::sin(yaw) * dx + std::cos(yaw) * dy;  // -3.5372 m (right)
  const int row = static_cast<int>(std::nearbyint(x / 0.5 + 100));
  const int col = static_cast<int>(std::nearbyint(y / 0.5 + 100));
  EXPECT_EQ(labels->instance[0][row][col].item<int>(), 1) << "the car is the window's first instance";
  EXPECT_EQ(labels->segmentation[0][row][col].item<int>(), 1);
  EXPECT_EQ(labels->instance[0][100][100].item<int>(), 0);
  EXPECT_EQ(VisibilityLevel("v0-40"), 1);
  EXPECT_EQ(VisibilityLevel("v80-100"), 4);
  EXPECT_EQ(VisibilityLevel(""), 4);
}

TEST(DatasetLabelsTest, MapCacheRasterisesTheLocationsExpansion) {
  const std::string root = nuscenes::testing::FreshDir();
  nuscenes::testing::MakeFixture(8).Write(root);
  std::filesystem::create_directories(root + "/maps/expansion");
  // A 20 x 10 m drivable square around global (10, 4) and a lane inside it.
  std::ofstream(root + "/maps/expansion/boston-seaport.json") << R"({
    "version": "1.3", "canvas_edge": [100, 100],
    "node": [{"token": "n1", "x": 0, "y": -1}, {"token": "n2", "x": 20, "y": -1},
             {"token": "n3", "x": 20, "y": 9}, {"token": "n4", "x": 0, "y": 9},
             {"token": "n5", "x": 0, "y": 3}, {"token": "n6", "x": 20, "y": 3},
             {"token": "n7", "x": 20, "y": 5}, {"token": "n8", "x": 0, "y": 5}],
    "polygon": [{"token": "p1", "exterior_node_tokens": ["n1", "n2", "n3", "n4"], "holes": []},
                {"token": "p2", "exterior_node_tokens": ["n5", "n6", "n7", "n8"], "holes": []}],
    "drivable_area": [{"token": "d1", "polygon_tokens": ["p1"]}],
    "lane": [{"token": "l1", "polygon_token": "p2"}]})";
  auto db = nuscenes::Database::Load(root, "v1.0-mini");
  ASSERT_TRUE(db.ok()) << db.status();
  const nuscenes::Row sample = (*db)->SceneSamples((*db)->FindSceneByName("scene-0061"))[0];
  MapCache cache(root);
  auto map = cache.ForSample(**db, sample);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ((*map)->location, "boston-seaport");
  // Key frame 0: LIDAR ego at the origin with yaw 0.06; ego origin is inside the square.
  const auto& pose = (*db)->LidarEgoPose(sample);
  const Eigen::Matrix4d m = nuscenes::EgoToGlobal(pose).Matrix();
  at::Tensor hd = RasterizeMapTensor(**map, m, geometry::BevGrid{});
  EXPECT_EQ(hd.sizes(), (std::vector<int64_t>{2, 200, 200}));
  EXPECT_EQ(hd[0][110][100].item<int>(), 1) << "5 m ahead is drivable";
  EXPECT_EQ(hd[0][90][100].item<int>(), 0) << "5 m behind is not";
  EXPECT_EQ(hd[1][110][108].item<int>(), 1) << "the lane at y 3..5 m (ego yaw is small)";
  EXPECT_EQ(hd[1][110][100].item<int>(), 0);
  auto again = cache.ForSample(**db, sample);
  EXPECT_EQ(again->get(), map->get()) << "loaded once per location";
  std::filesystem::remove(root + "/maps/expansion/boston-seaport.json");
  MapCache fresh(root);
  auto missing = fresh.ForSample(**db, sample);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("boston-seaport.json"), std::string::npos);
}

}  // namespace
}  // namespace tbp::labels
