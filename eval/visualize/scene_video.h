// SceneVideo: one scene's pictures as a video file (OpenCV VideoWriter).
//
// Codec: Debian 12's OpenCV 4.6 writes through FFmpeg, which has libx264: H.264 ('avc1' into
// .mp4) is what browsers and previews play (MPEG-4 part 2, 'mp4v', mostly is not). Open()
// asks for 'avc1' when the path ends in .mp4, then 'mp4v' (an FFmpeg without x264), then
// Motion-JPEG ('MJPG') into the same path with .avi, which OpenCV's own AVI writer always
// has; path() and fourcc() tell what was written. Other extensions use 'MJPG' as given.
// Frames: BGR or grey CV_8U; a frame of another size than Open's is resized to it (the
// encoders need one size per file). Odd sizes are padded with white to even ones (4:2:0
// chroma needs them): the file's frame size is size_written(). Close() (or the destructor)
// finishes the file; Add() after Close() is an error.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "core/status.h"

namespace cv {
class VideoWriter;
}

namespace tbp::visualize {

class SceneVideo {
 public:
  SceneVideo();
  ~SceneVideo();
  SceneVideo(const SceneVideo&) = delete;
  SceneVideo& operator=(const SceneVideo&) = delete;

  Status Open(const std::string& path, double fps, cv::Size size);
  Status Add(const cv::Mat& frame);
  Status Close();

  const std::string& path() const { return path_; }
  const std::string& fourcc() const { return fourcc_; }
  cv::Size size_written() const { return written_size_; }
  int frames() const { return frames_; }

 private:
  std::unique_ptr<cv::VideoWriter> writer_;
  std::string path_, fourcc_;
  cv::Size size_, written_size_;
  int frames_ = 0;
};

}  // namespace tbp::visualize
