// Small pieces of the generator: tokens, quaternions, the rig, splits, the road network.
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "data/synthetic/camera_rig.h"
#include "data/synthetic/geometry.h"
#include "data/synthetic/map_writer.h"
#include "data/synthetic/road_network.h"
#include "data/synthetic/route.h"
#include "data/synthetic/splits.h"
#include "data/synthetic/tokens.h"

namespace tbp::synthetic {
namespace {

TEST(TokensTest, ThirtyTwoHexAndUniqueAndSeeded) {
  TokenFactory a(1), b(2);
  std::set<std::string> seen;
  for (int i = 0; i < 2000; ++i) {
    const std::string t = a.Make("sample", 0, i);
    ASSERT_EQ(t.size(), 32u);
    ASSERT_EQ(t.find_first_not_of("0123456789abcdef"), std::string::npos) << t;
    seen.insert(t);
    seen.insert(a.Make("sample_data", 0, i));
  }
  EXPECT_EQ(seen.size(), 4000u);
  EXPECT_EQ(a.Make("scene", 3), TokenFactory(1).Make("scene", 3));
  EXPECT_NE(a.Make("scene", 3), b.Make("scene", 3));
}

TEST(GeometryTest, YawQuaternionIsWxyzAndUnit) {
  const auto q = YawToWxyz(M_PI / 2);
  EXPECT_NEAR(q[0], std::sqrt(0.5), 1e-12);  // w first
  EXPECT_NEAR(q[3], std::sqrt(0.5), 1e-12);  // z last
  EXPECT_NEAR(q[1], 0, 1e-12);
  const auto e = ToWxyz(YawQuaternion(M_PI / 2));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(e[i], q[i], 1e-12);
}

TEST(GeometryTest, BoxCornersFollowYaw) {
  Box3 box;
  box.center = Vec3(10, 5, 1);
  box.yaw = M_PI / 2;       // heading +y
  box.wlh = Vec3(2, 4, 2);  // 4 m long
  const auto c = box.Corners();
  // Corner 1|2|4 = front-left-top: 2 m ahead (+y), 1 m to the left (-x), 1 m up.
  EXPECT_NEAR(c[7].x(), 9, 1e-9);
  EXPECT_NEAR(c[7].y(), 7, 1e-9);
  EXPECT_NEAR(c[7].z(), 2, 1e-9);
}

TEST(CameraRigTest, FrontCameraMatchesTheRealRotationAndScaledIntrinsics) {
  const auto rig = MakeNuScenesRig(400, 225);
  ASSERT_EQ(rig.size(), 6u);
  EXPECT_EQ(rig[0].channel, "CAM_FRONT_LEFT");
  EXPECT_EQ(rig[1].channel, "CAM_FRONT");
  const auto q = ToWxyz(Eigen::Quaterniond(rig[1].sensor_to_ego.linear()));
  // The real CAM_FRONT rotation is [0.49980, -0.50303, 0.49978, -0.49737].
  EXPECT_NEAR(q[0], 0.5, 1e-9);
  EXPECT_NEAR(q[1], -0.5, 1e-9);
  EXPECT_NEAR(q[2], 0.5, 1e-9);
  EXPECT_NEAR(q[3], -0.5, 1e-9);
  EXPECT_NEAR(rig[1].K(0, 0), 1266.417 / 4, 1e-9);
  EXPECT_NEAR(rig[1].K(0, 2), (816.267 + 0.5) / 4 - 0.5, 1e-9);
  // CAM_BACK looks backwards: its optical axis is ego -x.
  const Eigen::Vector3d axis = rig[4].sensor_to_ego.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(axis.x(), -1, 1e-9);
}

TEST(SplitsTest, EveryScenePlannedOnceWithAValScene) {
  for (int n : {1, 2, 3, 5, 10, 11, 23}) {
    const auto plan = PlanScenes(n, "v1.0-mini");
    const auto js = SplitsJson(plan);
    std::multiset<std::string> names;
    for (const auto& s : js["train"]) names.insert(s.get<std::string>());
    for (const auto& s : js["val"]) names.insert(s.get<std::string>());
    ASSERT_EQ(names.size(), static_cast<size_t>(n));
    for (const auto& p : plan) EXPECT_EQ(names.count(p.name), 1u) << p.name;
    if (n >= 2) EXPECT_GE(js["val"].size(), 1u) << n;
    EXPECT_GE(js["train"].size(), 1u) << n;
  }
  // Mini-sized sets reuse the real mini names, val from mini_val.
  const auto plan = PlanScenes(10, "v1.0-mini");
  EXPECT_EQ(SplitsJson(plan)["val"], nlohmann::ordered_json({"scene-0103", "scene-0916"}));
  EXPECT_EQ(PlanScenes(3, "v1.0-trainval")[0].name, "scene-0001");
}

RoadNetwork TestNetwork(bool right_hand) {
  RoadNetwork::Params p;
  p.grid = 3;
  p.spacing = 60;
  p.margin = 40;
  p.right_hand = right_hand;
  return RoadNetwork(p);
}

TEST(RoadNetworkTest, LanesSitOnTheTrafficSideAndAreDrivable) {
  for (bool rh : {true, false}) {
    const RoadNetwork net = TestNetwork(rh);
    ASSERT_EQ(net.lanes().size(), 24u);  // 12 roads x 2 directions
    for (const Lane& lane : net.lanes()) {
      const Vec2 mid = 0.5 * (lane.start + lane.end);
      EXPECT_TRUE(net.IsDrivable(mid.x(), mid.y()));
      // The road axis is to the driver's left (right-hand traffic) or right.
      const Vec2 axis_side = mid - (rh ? 1.0 : -1.0) * lane.right * 1.75;
      const Vec2 a = net.NodePos(lane.from_node), b = net.NodePos(lane.to_node);
      const double dist_to_axis =
          std::abs((b - a).x() * (axis_side - a).y() - (b - a).y() * (axis_side - a).x()) / (b - a).norm();
      EXPECT_NEAR(dist_to_axis, 0.0, 1e-9);
    }
    // Block interiors are not drivable; the sidewalk is beside the curb.
    EXPECT_EQ(net.GroundAt(70, 70), GroundClass::kGrass);
    EXPECT_EQ(net.GroundAt(70, 40 + 7.5), GroundClass::kSidewalk);
    EXPECT_FALSE(net.IsDrivable(70, 70));
  }
}

TEST(RoadNetworkTest, RoutesAreContinuousAndNeverUTurn) {
  const RoadNetwork net = TestNetwork(true);
  Rng rng(5);
  for (int lane = 0; lane < static_cast<int>(net.lanes().size()); ++lane) {
    const Route r = BuildLaneRoute(net, lane, 400, rng);
    EXPECT_GE(r.path.Length(), 400);
    const auto& pts = r.path.points();
    for (size_t i = 1; i < pts.size(); ++i) {
      ASSERT_LT((pts[i] - pts[i - 1]).norm(), 80.0);
      ASSERT_TRUE(net.IsDrivable(pts[i].x(), pts[i].y())) << pts[i].transpose();
    }
    for (double s = 0; s + 1 < r.path.Length(); s += 1.0) {
      const double turn = std::abs(WrapAngle(r.path.At(s + 1).yaw - r.path.At(s).yaw));
      ASSERT_LT(turn, M_PI / 2) << "lane " << lane << " s " << s;
    }
  }
}

TEST(MapExpansionTest, HasEveryLayerKeyAndVersion) {
  const RoadNetwork net = TestNetwork(true);
  const auto doc = BuildMapExpansion(net, "boston-seaport", TokenFactory(3));
  EXPECT_EQ(doc["version"], "1.3");
  ASSERT_EQ(doc["canvas_edge"].size(), 2u);
  for (const char* key : {"node", "line", "polygon", "drivable_area", "road_segment", "road_block", "lane",
                          "ped_crossing", "walkway", "stop_line", "carpark_area", "road_divider", "lane_divider",
                          "traffic_light", "lane_connector", "arcline_path_3", "connectivity"}) {
    EXPECT_TRUE(doc.contains(key)) << key;
  }
  EXPECT_EQ(doc["lane"].size(), 24u);
  ASSERT_EQ(doc["drivable_area"].size(), 1u);
  EXPECT_EQ(doc["drivable_area"][0]["polygon_tokens"].size(), 1u);
  // Every node a polygon or line names exists.
  std::set<std::string> nodes, polygons;
  for (const auto& n : doc["node"]) nodes.insert(n["token"].get<std::string>());
  for (const auto& p : doc["polygon"]) {
    polygons.insert(p["token"].get<std::string>());
    for (const auto& t : p["exterior_node_tokens"]) EXPECT_TRUE(nodes.count(t.get<std::string>()));
    for (const auto& h : p["holes"])
      for (const auto& t : h["node_tokens"]) EXPECT_TRUE(nodes.count(t.get<std::string>()));
  }
  for (const auto& l : doc["lane"]) EXPECT_TRUE(polygons.count(l["polygon_token"].get<std::string>()));
  EXPECT_EQ(doc["drivable_area"][0]["polygon_tokens"][0].get<std::string>().size(), 32u);
  // The drivable polygon has the 4 blocks of a 3x3 grid as holes.
  for (const auto& p : doc["polygon"]) {
    if (p["token"] == doc["drivable_area"][0]["polygon_tokens"][0]) EXPECT_EQ(p["holes"].size(), 4u);
  }
}

}  // namespace
}  // namespace tbp::synthetic
