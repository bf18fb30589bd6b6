// The renderer against hand-computed projections: a box in front of CAM_FRONT lands where
// the pinhole model says and is drawn there in the JPEG; a box behind the camera draws nothing.
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "data/synthetic/renderer.h"

namespace tbp::synthetic {
namespace {

constexpr int kFront = 1;  // CAM_FRONT in the rig order

SceneBox MakeBox(int id, Vec3 center, Vec3 wlh, std::array<uint8_t, 3> bgr) {
  SceneBox b;
  b.id = id;
  b.box.center = center;
  b.box.yaw = 0;
  b.box.wlh = wlh;
  b.bgr = bgr;
  b.style = BodyStyle::kCycle;  // plain body colour above 45% of the height
  return b;
}

TEST(ProjectionTest, BoxInFrontOfCamFrontIsDrawnWhereComputedByHand) {
  const CameraRenderer r(MakeNuScenesRig(400, 225)[kFront], nullptr);
  const Eigen::Isometry3d ego = Eigen::Isometry3d::Identity();
  // A 2 x 2 x 2 m box centred at (20, 2, 1): its face towards the camera is the plane x = 19.
  const SceneBox box = MakeBox(7, Vec3(20, 2, 1), Vec3(2, 2, 2), {0, 0, 250});

  // By hand: CAM_FRONT at (1.70079, 0.01595, 1.51096), looking along ego +x; at 400x225
  // fx = fy = 1266.417/4 = 316.60425, cx = (816.267+0.5)/4-0.5 = 203.69175,
  // cy = (491.507+0.5)/4-0.5 = 122.50175. The face centre (19, 2, 1) is at camera
  // X = -(2-0.01595) = -1.98405, Y = -(1-1.51096) = 0.51096, Z = 19-1.70079 = 17.29921:
  // u = 203.69175 + 316.60425*X/Z = 167.3803, v = 122.50175 + 316.60425*Y/Z = 131.8532.
  Vec2 uv;
  ASSERT_TRUE(r.Project(ego, Vec3(19, 2, 1), &uv));
  EXPECT_NEAR(uv.x(), 167.3803, 1e-3);
  EXPECT_NEAR(uv.y(), 131.8532, 1e-3);

  const RenderOutput out = r.Render(ego, {box});
  EXPECT_EQ(out.ids.at<int>(132, 167), 7);
  // Silhouette edges by hand: left edge y = 3 at x = 19 -> u = 149.08; right edge y = 1 at
  // x = 21 -> u = 187.55. Outside them there is no box.
  EXPECT_EQ(out.ids.at<int>(132, 152), 7);
  EXPECT_EQ(out.ids.at<int>(132, 184), 7);
  EXPECT_EQ(out.ids.at<int>(132, 145), -1);
  EXPECT_EQ(out.ids.at<int>(132, 192), -1);
  EXPECT_GT(out.silhouette_pixels.at(7), 500);

  // Written as JPEG and read back: the upper part of the face (65-85% of the height, rows
  // 119-125 by the same formula; below 45% a cycle-style body is painted dark) has the shaded
  // face colour (the face normal is -x; the sun is behind it, so only ambient: 0.45 x 250 red).
  const std::string path =
      (std::filesystem::temp_directory_path() / ("tbp_projection_" + std::to_string(::getpid()) + ".jpg")).string();
  ASSERT_TRUE(cv::imwrite(path, out.image, {cv::IMWRITE_JPEG_QUALITY, 90}));
  const cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  std::filesystem::remove(path);
  ASSERT_EQ(back.cols, 400);
  ASSERT_EQ(back.rows, 225);
  const cv::Vec3b expected = CameraRenderer::Shade(cv::Vec3b(0, 0, 250), Vec3(-1, 0, 0));
  EXPECT_NEAR(expected[2], 112, 1);
  const cv::Scalar mean = cv::mean(back(cv::Rect(162, 119, 11, 7)));
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(mean[c], expected[c], 10.0) << "channel " << c;
  // Left of the box: sky-or-ground colours, nowhere near that red.
  const cv::Vec3b outside = back.at<cv::Vec3b>(132, 135);
  EXPECT_GT(outside[0] + outside[1], 100);
}

TEST(ProjectionTest, BoxBehindTheCameraDrawsNothing) {
  const CameraRenderer r(MakeNuScenesRig(400, 225)[kFront], nullptr);
  const Eigen::Isometry3d ego = Eigen::Isometry3d::Identity();
  const SceneBox behind = MakeBox(3, Vec3(-10, 0, 1), Vec3(2, 4, 2), {0, 0, 250});
  Vec2 uv;
  EXPECT_FALSE(r.Project(ego, behind.box.center, &uv));
  const RenderOutput empty = r.Render(ego, {});
  const RenderOutput out = r.Render(ego, {behind});
  EXPECT_EQ(cv::countNonZero(out.ids >= 0), 0);
  EXPECT_TRUE(out.silhouette_pixels.empty());
  EXPECT_EQ(cv::norm(out.image, empty.image, cv::NORM_INF), 0.0);
}

TEST(ProjectionTest, BoxAcrossTheCameraPlaneIsClippedNotMirrored) {
  const CameraRenderer r(MakeNuScenesRig(400, 225)[kFront], nullptr);
  const Eigen::Isometry3d ego = Eigen::Isometry3d::Identity();
  // From x = 0.5 to 8.5, on the left: partly behind CAM_FRONT (x = 1.70), mostly in front.
  const SceneBox box = MakeBox(4, Vec3(4.5, 4, 1), Vec3(2, 8, 2), {0, 0, 250});
  const RenderOutput out = r.Render(ego, {box});
  const int drawn = cv::countNonZero(out.ids == 4);
  EXPECT_GT(drawn, 100);
  // A box on the left is drawn only on the left half of the image.
  EXPECT_EQ(cv::countNonZero(out.ids(cv::Rect(210, 0, 190, 225)) == 4), 0);
}

}  // namespace
}  // namespace tbp::synthetic
