// Warping BEV maps between ego frames (docs/evaluation.md).
//
// Two behaviours, switchable because they differ in turns:
//   kFieryExact  FIERY's warp_features: theta = [[cos, -sin, ty/E], [sin, cos, -tx/E]]
//                through affine_grid / grid_sample (align_corners = false, zeros padding).
//                In metric terms the output at (X, Y) samples the input at
//                (cos X + sin Y - tx, -sin X + cos Y + ty): rotation about the grid centre,
//                lateral translation sign flipped and translation not rotated. The protocol's
//                labels use this, so numbers stay comparable to the paper.
//   kRigid       the proper rigid transform: if `motion` maps input-frame points into the
//                output frame (p_out = R p_in + t), the output at p samples R^T (p - t).
// Only tx, ty and rz of the 6-vector are used. Vector-valued maps (offset, flow) are
// resampled, not rotated, as FIERY does.
#pragma once

#include <ATen/core/Tensor.h>

#include "data/labels/ego_motion.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

enum class WarpMode { kFieryExact, kRigid };
enum class WarpSampling { kNearest, kBilinear };

// x: [C, rows, cols] or [N, C, rows, cols], floating point. Returns the same shape.
at::Tensor WarpBev(const at::Tensor& x, const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode,
                   WarpSampling sampling);

}  // namespace tbp::labels
