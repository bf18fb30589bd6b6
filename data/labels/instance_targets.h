// Per-instance regression targets from instance maps (docs/evaluation.md).
//
// Centre of an instance: (nearbyint(mean row), nearbyint(mean col)) of its pixels
// (half-to-even, as torch.round). Heatmap: max over instances of exp(-|p - c|^2 / sigma^2)
// over the whole grid (sigma^2, not 2 sigma^2). Offset: c - p on the instance's pixels,
// kIgnore elsewhere. Flow at t: for instances present at t and, after warping frame t+1
// into frame t, still on the grid: (warped centre - centre at t) on the instance's pixels
// at t; kIgnore elsewhere. All in pixel units, channel 0 = rows (forward), 1 = cols (left).
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <map>
#include <utility>

namespace tbp::labels {

inline constexpr float kIgnore = 255.0f;

using Centres = std::map<int, std::pair<double, double>>;  // id -> (row, col)

// A [2, rows, cols] vector target as two CV_32F planes: [0] rows, [1] cols.
using VectorPlanes = std::array<cv::Mat, 2>;

// instance: CV_32S [rows, cols].
Centres InstanceCentres(const cv::Mat& instance);
// CV_32F [rows, cols].
cv::Mat CentreHeatmap(const cv::Mat& instance, const Centres& centres, double sigma);
VectorPlanes OffsetTarget(const cv::Mat& instance, const Centres& centres);
// instance_next_in_t: frame t+1's instance map warped into frame t (CV_32S).
VectorPlanes FlowTarget(const cv::Mat& instance_t, const Centres& centres_t, const cv::Mat& instance_next_in_t);
// Both planes filled with kIgnore.
VectorPlanes IgnoredVector(int rows, int cols);

}  // namespace tbp::labels
