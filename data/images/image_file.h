// Reading a camera image file, torch-free: the decode node, the trainer and `tbp check --images`
// read images this one way, so the checker refuses exactly the files a run would fail on.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "core/status.h"

namespace tbp::stages {

// Decodes an image file (BGR). Missing, empty, unreadable, truncated (a JPEG must end with
// its EOI marker) or undecodable files are DATA_LOSS / NOT_FOUND errors naming the path.
StatusOr<cv::Mat> ReadCameraImage(const std::string& path);

}  // namespace tbp::stages
