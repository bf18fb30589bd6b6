// Warping BEV tensors between ego frames: the temporal buffer's and the trainer's warp of
// feature maps (bilinear or nearest, differentiable), with the two warps of
// data/labels/grid_warp.h, through LibTorch's affine_grid / grid_sample.
#pragma once

#include <ATen/core/Tensor.h>

#include "data/labels/ego_motion.h"
#include "data/labels/grid_warp.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

// x: [C, rows, cols] or [N, C, rows, cols], floating point. Returns the same shape.
at::Tensor WarpBev(const at::Tensor& x, const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode,
                   WarpSampling sampling);

}  // namespace tbp::labels
