// ComposeSample's layout, worked by hand from the documented formula, and where each
// camera lands (uniform images of distinct colours, checked at their tiles' centres).
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "eval/visualize/bev_render.h"
#include "eval/visualize/compose.h"

namespace tbp::visualize {
namespace {

// Camera i (kCameraChannels order) as a uniform 160x90 image of its own colour.
std::vector<cv::Mat> Cameras() {
  std::vector<cv::Mat> cams;
  for (int i = 0; i < 6; ++i) cams.emplace_back(90, 160, CV_8UC3, cv::Scalar(20 + 30 * i, 200 - 30 * i, 90));
  return cams;
}

cv::Vec3b CameraColour(int i) { return cv::Vec3b(20 + 30 * i, 200 - 30 * i, 90); }

TEST(ComposeSample, LayoutAndPlacement) {
  const cv::Mat gt(100, 100, CV_8UC3, cv::Scalar(0, 255, 0));
  const cv::Mat pred(100, 100, CV_8UC3, cv::Scalar(255, 0, 255));
  const cv::Mat m = ComposeSample(Cameras(), gt, pred, "scene-0001 sample 3");
  // H = 22 + 100 = 122, tile 61 high, round(61 * 16 / 9) = round(108.44) = 108 wide:
  // (3 * 108 + 2 * 100) x (28 + 122).
  ASSERT_EQ(m.cols, 524);
  ASSERT_EQ(m.rows, 150);
  // Tile centres: x = 54 + 108 col, y = 28 + 30 + 61 row (channel names sit top left).
  auto tile = [&](int row, int col) { return m.at<cv::Vec3b>(28 + 30 + 61 * row, 54 + 108 * col); };
  EXPECT_EQ(tile(0, 0), CameraColour(5));  // FRONT_LEFT
  EXPECT_EQ(tile(0, 1), CameraColour(0));  // FRONT
  EXPECT_EQ(tile(0, 2), CameraColour(1));  // FRONT_RIGHT
  EXPECT_EQ(tile(1, 0), CameraColour(4));  // BACK_LEFT
  EXPECT_EQ(tile(1, 1), CameraColour(3));  // BACK
  EXPECT_EQ(tile(1, 2), CameraColour(2));  // BACK_RIGHT
  // The panels: GT from x = 324, prediction from x = 424, both from y = 28 + 22 = 50.
  EXPECT_EQ(m.at<cv::Vec3b>(50, 324), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(m.at<cv::Vec3b>(149, 423), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(m.at<cv::Vec3b>(50, 424), cv::Vec3b(255, 0, 255));
  EXPECT_EQ(m.at<cv::Vec3b>(149, 523), cv::Vec3b(255, 0, 255));
  EXPECT_NE(m.at<cv::Vec3b>(49, 424), cv::Vec3b(255, 0, 255));  // label band above
}

TEST(ComposeSample, MissingGroundTruthAndCameras) {
  std::vector<cv::Mat> cams = Cameras();
  cams[3] = cv::Mat();  // BACK missing
  cams.resize(5);       // FRONT_LEFT absent
  const cv::Mat pred(80, 60, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat m = ComposeSample(cams, cv::Mat(), pred, "t");
  // B = the prediction's 60x80: H = 102, tile 51 x round(51 * 16 / 9) = 91.
  ASSERT_EQ(m.cols, 3 * 91 + 2 * 60);
  ASSERT_EQ(m.rows, 28 + 102);
  EXPECT_EQ(m.at<cv::Vec3b>(28 + 51 + 48, 91 + 3), cv::Vec3b(128, 128, 128));  // BACK: grey tile
  EXPECT_EQ(m.at<cv::Vec3b>(28 + 48, 3), cv::Vec3b(128, 128, 128));            // FRONT_LEFT too
  EXPECT_EQ(m.at<cv::Vec3b>(28 + 22 + 2, 273 + 2), kBackground);               // blank GT panel
  EXPECT_EQ(m.at<cv::Vec3b>(28 + 22 + 2, 333 + 2), cv::Vec3b(10, 20, 30));     // prediction
}

TEST(ComposeSample, PredictionOfAnotherSizeIsResized) {
  const cv::Mat gt(100, 100, CV_8UC3, cv::Scalar(0, 255, 0));
  const cv::Mat pred(50, 50, CV_8UC3, cv::Scalar(255, 0, 255));
  const cv::Mat m = ComposeSample(Cameras(), gt, pred, "t");
  ASSERT_EQ(m.size(), cv::Size(524, 150));
  EXPECT_EQ(m.at<cv::Vec3b>(149, 523), cv::Vec3b(255, 0, 255));
  EXPECT_THROW(ComposeSample(Cameras(), gt, cv::Mat(), "t"), std::invalid_argument);
}

}  // namespace
}  // namespace tbp::visualize
