#include "data/images/image_ops.h"

#include <ATen/ATen.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace tbp::images {

StatusOr<ResizeCrop> PlanResizeCrop(int image_width, int image_height, int width, int height) {
  TBP_RET_CHECK(image_width > 0 && image_height > 0, "image size " << image_width << "x" << image_height);
  TBP_RET_CHECK(width > 0 && height > 0, "model input size " << width << "x" << height);
  ResizeCrop p;
  p.scale = static_cast<double>(width) / image_width;
  p.resized_width = width;
  p.resized_height = static_cast<int>(std::lround(image_height * p.scale));
  TBP_RET_CHECK(p.resized_height >= height, "a " << image_width << "x" << image_height << " image scaled to width "
                                                 << width << " is " << p.resized_height << " rows high, fewer than the "
                                                 << height << " the model takes");
  p.crop_top = p.resized_height - height;
  p.crop_left = 0;
  p.width = width;
  p.height = height;
  return p;
}

std::array<double, 9> AdjustIntrinsics(const std::array<double, 9>& k, const ResizeCrop& p) {
  std::array<double, 9> out = k;
  for (int c = 0; c < 3; ++c) {  // first two rows scale: fx, skew, cx and fy, cy
    out[c] *= p.scale;
    out[3 + c] *= p.scale;
  }
  out[2] -= p.crop_left;
  out[5] -= p.crop_top;
  return out;
}

std::array<double, 9> PreparedIntrinsics(std::array<double, 9> k, int calibrated_width, int file_width,
                                         const ResizeCrop& plan) {
  if (calibrated_width > 0 && calibrated_width != file_width) {
    const double s = static_cast<double>(file_width) / calibrated_width;
    for (int i = 0; i < 6; ++i) k[i] *= s;
  }
  return AdjustIntrinsics(k, plan);
}

at::Tensor PrepareImage(const cv::Mat& bgr, const ResizeCrop& p, const std::array<float, 3>& mean,
                        const std::array<float, 3>& std) {
  cv::Mat resized;
  cv::resize(bgr, resized, cv::Size(p.resized_width, p.resized_height), 0, 0, cv::INTER_LINEAR);
  cv::Mat cropped = resized(cv::Rect(p.crop_left, p.crop_top, p.width, p.height));
  cv::Mat rgb;
  cv::cvtColor(cropped, rgb, cv::COLOR_BGR2RGB);
  at::Tensor t = at::from_blob(rgb.data, {p.height, p.width, 3}, at::kByte).permute({2, 0, 1}).to(at::kFloat) / 255.0;
  at::Tensor m = at::tensor({mean[0], mean[1], mean[2]}).view({3, 1, 1});
  at::Tensor s = at::tensor({std[0], std[1], std[2]}).view({3, 1, 1});
  return ((t - m) / s).contiguous();
}

}  // namespace tbp::images
