// Reading a camera image file, torch-free: the decode node, the trainer and `tbp check --images`
// read images this one way, so the checker refuses exactly the files a run would fail on.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "core/status.h"

namespace tbp::images {

// Decodes an image file (BGR). Missing, empty, unreadable, truncated (a JPEG must end with
// its EOI marker) or undecodable files are DATA_LOSS / NOT_FOUND errors naming the path.
StatusOr<cv::Mat> ReadCameraImage(const std::string& path);

}  // namespace tbp::images

// The old spelling of every tbp::images name (tbp::stages::ReadCameraImage, PrepareImage: image_ops.h
// includes this file), kept for one release; see model/names/model_namespace.h.
#ifndef TBP_WITHOUT_OLD_STAGES_NAMES
namespace tbp::stages {
using namespace ::tbp::images;  // NOLINT(google-build-using-namespace)
}  // namespace tbp::stages
#endif
