// Visibility levels from rendered id buffers over all six cameras.
#include <gtest/gtest.h>

#include "data/synthetic/visibility.h"

namespace tbp::synthetic {
namespace {

SceneBox Box(int id, Vec3 c, Vec3 wlh) {
  SceneBox b;
  b.id = id;
  b.box.center = c;
  b.box.wlh = wlh;
  return b;
}

VisibilityAccumulator SeeAll(const std::vector<SceneBox>& boxes) {
  VisibilityAccumulator acc;
  for (const CameraModel& cam : MakeNuScenesRig(400, 225)) {
    acc.AddCamera(CameraRenderer(cam, nullptr).Render(Eigen::Isometry3d::Identity(), boxes));
  }
  return acc;
}

TEST(VisibilityTest, TokenThresholds) {
  EXPECT_EQ(TokenForFraction(0.0), "1");
  EXPECT_EQ(TokenForFraction(0.39), "1");
  EXPECT_EQ(TokenForFraction(0.4), "2");
  EXPECT_EQ(TokenForFraction(0.65), "3");
  EXPECT_EQ(TokenForFraction(0.8), "4");
  EXPECT_EQ(TokenForFraction(1.0), "4");
}

TEST(VisibilityTest, FullyOccludedBoxIsLevelOne) {
  // A 3.5 m high bus 15 m ahead hides a small car 30 m ahead from every camera.
  const SceneBox bus = Box(1, Vec3(15, 0, 1.75), Vec3(3, 3, 3.5));
  const SceneBox car = Box(2, Vec3(30, 0, 0.75), Vec3(1.5, 1.5, 1.5));
  const VisibilityAccumulator acc = SeeAll({bus, car});
  EXPECT_EQ(acc.Fraction(2), 0.0);
  EXPECT_EQ(acc.Token(2), "1");
  EXPECT_EQ(acc.Token(1), "4");
  // Without the bus the car is fully visible.
  EXPECT_EQ(SeeAll({car}).Token(2), "4");
}

TEST(VisibilityTest, HalfHiddenBoxIsPartlyVisible) {
  // A wall 10 m ahead covering y in [0, 6]: a car at 30 m spanning y in [-1, 1] shows about half.
  const SceneBox wall = Box(1, Vec3(10, 3, 2), Vec3(6, 0.5, 4));
  const SceneBox car = Box(2, Vec3(30, 0, 0.75), Vec3(2, 2, 1.5));
  const VisibilityAccumulator acc = SeeAll({wall, car});
  EXPECT_GT(acc.Fraction(2), 0.2);
  EXPECT_LT(acc.Fraction(2), 0.8);
}

TEST(VisibilityTest, BoxNoCameraSeesIsLevelOne) {
  // Under the ego (the cameras sit above it and look outwards).
  EXPECT_EQ(SeeAll({Box(5, Vec3(0.5, 0, 0.2), Vec3(0.3, 0.3, 0.3))}).Token(5), "1");
}

}  // namespace
}  // namespace tbp::synthetic
