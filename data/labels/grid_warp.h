// Warping label planes between ego frames, torch-free (docs/evaluation.md).
//
// Two behaviours, switchable because they differ in turns:
//   kFieryExact  FIERY's warp_features: theta = [[cos, -sin, ty/E], [sin, cos, -tx/E]]
//                as affine_grid / grid_sample take it (align_corners = false, zeros
//                padding). In metric terms the output at (X, Y) samples the input at
//                (cos X + sin Y - tx, -sin X + cos Y + ty): rotation about the grid centre,
//                lateral translation sign flipped and translation not rotated. The protocol's
//                labels use this, so numbers stay comparable to the paper.
//   kRigid       the proper rigid transform: if `motion` maps input-frame points into the
//                output frame (p_out = R p_in + t), the output at p samples R^T (p - t).
// Only tx, ty and rz of the 6-vector are used. Vector-valued maps (offset, flow) are
// resampled, not rotated, as FIERY does.
//
// NearestWarp evaluates grid_sample's nearest sampling with theta rounded to float32, as
// FIERY builds it, and the coordinates in double precision. LibTorch computes those in
// float32 (data/labels/bev_warp.h, the warp of feature maps), so the two pick different
// cells where a source coordinate lies within float32 rounding of a half-cell boundary, and
// only there (tests/labels/warp_test.cc measures it).
#pragma once

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <vector>

#include "data/labels/ego_motion.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

enum class WarpMode { kFieryExact, kRigid };
enum class WarpSampling { kNearest, kBilinear };

// The 2x3 theta that maps normalised output coordinates (u = column, v = row, in [-1, 1])
// to normalised input coordinates, each entry rounded to float32.
using WarpTheta = std::array<std::array<double, 3>, 2>;
WarpTheta BevWarpTheta(const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode);

// Nearest-sampling warp of single-channel [rows, cols] planes of the grid, for one motion:
// the source cell of every output cell is found once and applied to each plane.
class NearestWarp {
 public:
  NearestWarp(const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode);

  // The warped plane, same size and type as `plane` (CV_32S, CV_32F or CV_8U); cells whose
  // source falls outside the grid are `outside`: 0 is grid_sample's zeros padding, right for
  // masks and heatmaps; vector targets pass their ignore value, since nothing is known there.
  cv::Mat Apply(const cv::Mat& plane, double outside = 0) const;

  // Output cell (r, c) samples input cell source(r, c) = row * cols + col, or -1 (outside).
  int32_t source(int r, int c) const { return source_[static_cast<size_t>(r) * cols_ + c]; }

 private:
  int rows_, cols_;
  std::vector<int32_t> source_;
};

}  // namespace tbp::labels
