// SceneVideo round trip: frames written with the codec Debian's OpenCV has, read back with
// VideoCapture, counted and compared (lossy codecs: mean colour within a tolerance).
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>

#include <unistd.h>

#include "eval/visualize/scene_video.h"

namespace tbp::visualize {
namespace {
namespace fs = std::filesystem;

class SceneVideoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tbp_video_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

cv::Scalar FrameColour(int k) { return cv::Scalar(40 * k, 200 - 40 * k, 120); }

// Reads every frame back; returns their count and checks the mean colours.
int ReadBack(const std::string& path, cv::Size size) {
  cv::VideoCapture cap(path);
  EXPECT_TRUE(cap.isOpened()) << path;
  int n = 0;
  cv::Mat frame;
  while (cap.read(frame)) {
    EXPECT_EQ(frame.size(), size);
    const cv::Scalar mean = cv::mean(frame(cv::Rect(8, 8, 40, 40)));  // inside the written area
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(mean[c], FrameColour(n)[c], 12) << "frame " << n << " channel " << c;
    ++n;
  }
  return n;
}

TEST_F(SceneVideoTest, Mp4RoundTrip) {
  SceneVideo video;
  // An odd size: written as 102 x 62.
  ASSERT_TRUE(video.Open((dir_ / "scene.mp4").string(), 2.0, {101, 61}).ok());
  EXPECT_EQ(video.size_written(), cv::Size(102, 62));
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(video.Add(cv::Mat(61, 101, CV_8UC3, FrameColour(k))).ok());
  }
  ASSERT_TRUE(video.Close().ok());
  // Debian 12's OpenCV has FFmpeg with libx264: H.264, which browsers play, not a fallback.
  EXPECT_EQ(video.path(), (dir_ / "scene.mp4").string());
  EXPECT_EQ(video.fourcc(), "avc1");
  EXPECT_EQ(ReadBack(video.path(), {102, 62}), 5);
}

TEST_F(SceneVideoTest, AviMjpgAndResizedFrames) {
  SceneVideo video;
  ASSERT_TRUE(video.Open((dir_ / "scene.avi").string(), 2.0, {64, 48}).ok());
  EXPECT_EQ(video.fourcc(), "MJPG");
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(video.Add(cv::Mat(96, 128, CV_8UC3, FrameColour(k))).ok());  // resized to 64x48
  }
  ASSERT_TRUE(video.Close().ok());
  EXPECT_EQ(ReadBack(video.path(), {64, 48}), 3);
}

TEST_F(SceneVideoTest, Errors) {
  SceneVideo video;
  EXPECT_FALSE(video.Add(cv::Mat(4, 4, CV_8UC3)).ok());
  EXPECT_FALSE(video.Open((dir_ / "x.mp4").string(), 0.0, {10, 10}).ok());
  ASSERT_TRUE(video.Open((dir_ / "x.mp4").string(), 2.0, {16, 16}).ok());
  EXPECT_FALSE(video.Open((dir_ / "y.mp4").string(), 2.0, {16, 16}).ok());
  EXPECT_FALSE(video.Add(cv::Mat()).ok());
  EXPECT_FALSE(video.Add(cv::Mat(16, 16, CV_32FC3)).ok());
}

}  // namespace
}  // namespace tbp::visualize
