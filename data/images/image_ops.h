// Image preparation for the model, independent of the graph: reading a camera image,
// FIERY's resize-and-crop generalised to any input size, intrinsics that follow it, and
// normalisation (docs/model.md "Notation and timing": 900x1600 -> x0.3 -> 270x480 ->
// top 46 rows cropped -> 224x480; fx, fy, cx scale by 0.3 and cy becomes 0.3 cy - 46).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <string>

#include <opencv2/core.hpp>

#include "core/status.h"
#include "data/images/image_file.h"

namespace tbp::images {

struct ResizeCrop {
  double scale = 1.0;  // applied to both axes
  int resized_width = 0, resized_height = 0;
  int crop_left = 0, crop_top = 0;  // removed after resizing
  int width = 0, height = 0;        // final size
};

// Scale to the target width, keep the bottom `height` rows, centre the width crop. Fails
// when the scaled image is smaller than the target.
StatusOr<ResizeCrop> PlanResizeCrop(int image_width, int image_height, int width, int height);

// Row-major 3x3 intrinsics of the original image -> of the prepared one.
std::array<double, 9> AdjustIntrinsics(const std::array<double, 9>& k, const ResizeCrop& plan);

// The intrinsics of the prepared image from the calibrated ones: the calibration refers to
// the stored image size (`calibrated_width`, 0 = unknown), so a file of another width
// (`file_width`) first rescales fx, fy, cx, cy; then AdjustIntrinsics. ImageDecodeNode and
// the trainer both prepare images this way.
std::array<double, 9> PreparedIntrinsics(std::array<double, 9> k, int calibrated_width, int file_width,
                                         const ResizeCrop& plan);

// Resize + crop + RGB + (x / 255 - mean) / std, as float32 [3, height, width].
at::Tensor PrepareImage(const cv::Mat& bgr, const ResizeCrop& plan, const std::array<float, 3>& mean,
                        const std::array<float, 3>& std);

inline constexpr std::array<float, 3> kImageNetMean = {0.485f, 0.456f, 0.406f};
inline constexpr std::array<float, 3> kImageNetStd = {0.229f, 0.224f, 0.225f};

}  // namespace tbp::images
