// PoseSync geometry against hand computation: pillar anchors, and a present-frame point
// projected through the pose chain of the present and of a past frame, with the points
// behind the camera or outside the image masked.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>

#include "model/posesync/posesync_ops.h"

namespace tbp::model {
namespace {

TEST(PillarPointsTest, AnchorsAndCellCentres) {
  PillarOptions o;
  o.z_min = -5;
  o.z_max = 3;
  o.anchors = 4;
  at::Tensor p = PillarPoints(o);
  EXPECT_EQ(p.sizes(), (std::vector<int64_t>{4, 200 * 200, 3}));
  const double z[4] = {-4.5, -5 + 0.5 + 7.0 / 3, -5 + 0.5 + 14.0 / 3, 2.5};  // -4.5, -2.17, 0.17, 2.5
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(p[k][0][2].item<float>(), z[k], 1e-5) << k;
  // q = i * Y + j: row i forward x, column j left y, cell centres.
  EXPECT_NEAR(p[0][0][0].item<float>(), -49.75, 1e-5);
  EXPECT_NEAR(p[0][0][1].item<float>(), -49.75, 1e-5);
  const int64_t q = 120 * 200 + 90;
  EXPECT_NEAR(p[0][q][0].item<float>(), -50 + 120.5 * 0.5, 1e-5);
  EXPECT_NEAR(p[0][q][1].item<float>(), -50 + 90.5 * 0.5, 1e-5);
}

// A forward-looking camera 1.5 m above the ego origin: camera z = ego x, camera x = -ego y,
// camera y = -ego z (nuScenes camera axes), i.e. the quaternion (0.5, -0.5, 0.5, -0.5).
at::Tensor FrontCamera() {
  at::Tensor e = at::eye(4, at::kDouble);
  const double r[3][3] = {{0, 0, 1}, {-1, 0, 0}, {0, -1, 0}};  // columns: camera x, y, z in ego
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) e[i][j] = r[i][j];
  e[2][3] = 1.5;
  return e;
}

at::Tensor Translation(double x, double y) {
  at::Tensor t = at::eye(4, at::kDouble);
  t[0][3] = x;
  t[1][3] = y;
  return t;
}

TEST(ProjectPillarsTest, PresentAndPastFramesThroughThePoseChain) {
  const double f = 500, cx = 400, cy = 225;
  at::Tensor k =
      at::tensor({f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0}, at::kDouble).view({1, 1, 3, 3}).expand({2, 1, 3, 3});
  at::Tensor cam = FrontCamera().view({1, 1, 4, 4}).expand({2, 1, 4, 4});
  // Present ego at global (100, 50); the past frame's ego 5 m behind it.
  at::Tensor poses = at::stack({Translation(95, 50), Translation(100, 50)}).view({2, 1, 4, 4});
  at::Tensor p = ProjectionMatrices(k, cam, poses, Translation(100, 50));
  // Points in the present ego frame: ahead-left and up, behind the ego, far off to the side.
  at::Tensor pts = at::tensor({10.0, 2.0, 0.5, -10.0, 0.0, 0.0, 10.0, 40.0, 0.0}, at::kFloat).view({1, 3, 3});
  auto [loc, mask] = ProjectPillars(p, pts, 450, 800);
  EXPECT_EQ(loc.sizes(), (std::vector<int64_t>{2, 1, 3, 1, 2}));
  EXPECT_EQ(mask.sizes(), (std::vector<int64_t>{2, 1, 3, 1}));
  // Present (t = 1): camera coords (-2, 1.0, 10): u = (500 * -2 / 10 + 400) / 800, v = (500 * 1 / 10 + 225) / 450.
  EXPECT_NEAR(loc[1][0][0][0][0].item<float>(), (f * -2 / 10 + cx) / 800, 1e-6);
  EXPECT_NEAR(loc[1][0][0][0][1].item<float>(), (f * 1.0 / 10 + cy) / 450, 1e-6);
  // Past (t = 0): the same world point is 15 m ahead of that frame's ego.
  EXPECT_NEAR(loc[0][0][0][0][0].item<float>(), (f * -2 / 15 + cx) / 800, 1e-6);
  EXPECT_NEAR(loc[0][0][0][0][1].item<float>(), (f * 1.0 / 15 + cy) / 450, 1e-6);
  EXPECT_TRUE(mask[1][0][0][0].item<bool>());
  EXPECT_TRUE(mask[0][0][0][0].item<bool>());
  EXPECT_FALSE(mask[1][0][1][0].item<bool>()) << "behind the camera";
  EXPECT_FALSE(mask[1][0][2][0].item<bool>()) << "outside the image (u < 0)";
  EXPECT_LT(loc[1][0][2][0][0].item<float>(), 0);
}

TEST(ProjectPillarsTest, ShapeErrorsNameTheArgument) {
  try {
    ProjectionMatrices(at::zeros({2, 3, 3}), at::zeros({2, 1, 4, 4}), at::zeros({2, 1, 4, 4}), at::eye(4));
    FAIL() << "expected an error";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what_without_backtrace()).find("intrinsics must be [T, N, 3, 3]"), std::string::npos);
  }
}

}  // namespace
}  // namespace tbp::model
