#include "eval/visualize/scene_video.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>
#include <vector>

namespace tbp::visualize {
namespace {
namespace fs = std::filesystem;

struct Attempt {
  std::string path;
  const char* fourcc;
};

// The FFmpeg backend first: with CAP_ANY OpenCV may try GStreamer, which builds a pipeline
// (and prints warnings) for plain file names.
bool TryOpen(cv::VideoWriter& writer, const Attempt& a, double fps, cv::Size size) {
  const int code = cv::VideoWriter::fourcc(a.fourcc[0], a.fourcc[1], a.fourcc[2], a.fourcc[3]);
  for (int api :
       {static_cast<int>(cv::CAP_FFMPEG), static_cast<int>(cv::CAP_OPENCV_MJPEG), static_cast<int>(cv::CAP_ANY)}) {
    try {
      if (writer.open(a.path, api, code, fps, size, true) && writer.isOpened()) return true;
    } catch (const cv::Exception&) {
      // A backend that does not take this codec throws on some builds; try the next.
    }
  }
  return false;
}

}  // namespace

SceneVideo::SceneVideo() = default;
SceneVideo::~SceneVideo() { Close().IgnoreError(); }

Status SceneVideo::Open(const std::string& path, double fps, cv::Size size) {
  if (writer_) return FailedPreconditionError("SceneVideo: " + path_ + " is already open");
  if (!(fps > 0) || size.width <= 0 || size.height <= 0) {
    return InvalidArgumentError(StrCat() << "SceneVideo: bad fps " << fps << " or size " << size.width << "x"
                                         << size.height);
  }
  size_ = size;
  written_size_ = {size.width + size.width % 2, size.height + size.height % 2};
  std::vector<Attempt> attempts;
  if (fs::path(path).extension() == ".mp4") {
    attempts = {{path, "avc1"}, {path, "mp4v"}, {fs::path(path).replace_extension(".avi").string(), "MJPG"}};
  } else {
    attempts = {{path, "MJPG"}};
  }
  auto writer = std::make_unique<cv::VideoWriter>();
  for (const Attempt& a : attempts) {
    if (TryOpen(*writer, a, fps, written_size_)) {
      writer_ = std::move(writer);
      path_ = a.path;
      fourcc_ = a.fourcc;
      frames_ = 0;
      return OkStatus();
    }
  }
  return UnimplementedError("SceneVideo: no video writer for " + path + " (tried avc1 and mp4v .mp4, MJPG .avi)");
}

Status SceneVideo::Add(const cv::Mat& frame) {
  if (!writer_) return FailedPreconditionError("SceneVideo: Add() without an open file");
  if (frame.empty() || frame.depth() != CV_8U || (frame.channels() != 1 && frame.channels() != 3)) {
    return InvalidArgumentError("SceneVideo: frames must be non-empty BGR or grey 8-bit images");
  }
  cv::Mat bgr = frame;
  if (frame.channels() == 1) cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
  if (bgr.size() != size_) cv::resize(bgr, bgr, size_, 0, 0, cv::INTER_AREA);
  if (written_size_ != size_) {
    cv::copyMakeBorder(bgr, bgr, 0, written_size_.height - size_.height, 0, written_size_.width - size_.width,
                       cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
  }
  writer_->write(bgr);
  ++frames_;
  return OkStatus();
}

Status SceneVideo::Close() {
  if (!writer_) return OkStatus();
  writer_->release();
  writer_.reset();
  std::error_code ec;
  if (fs::file_size(path_, ec) == 0 || ec) return DataLossError("SceneVideo: " + path_ + " was not written");
  return OkStatus();
}

}  // namespace tbp::visualize
