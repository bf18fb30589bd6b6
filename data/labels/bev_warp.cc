#include "data/labels/bev_warp.h"

#include <ATen/ATen.h>

#include <cmath>

namespace tbp::labels {
namespace {

// The 2x3 theta that maps normalised output coordinates (u = column, v = row, in
// [-1, 1]) to normalised input coordinates, for either warp.
at::Tensor Theta(const Pose6& m, const geometry::BevGrid& grid, WarpMode mode) {
  const double c = std::cos(m[5]), s = std::sin(m[5]);
  const double ex = grid.x.half_extent(), ey = grid.y.half_extent();
  double tu, tv;  // translation in normalised (column, row) units
  if (mode == WarpMode::kFieryExact) {
    tu = m[1] / ey;
    tv = -m[0] / ex;
  } else {
    // Input point R^T (p - t): rows X, columns Y; column = +Y, row = +X.
    const double tx = c * m[0] + s * m[1];
    const double ty = -s * m[0] + c * m[1];
    tu = -ty / ey;
    tv = -tx / ex;
  }
  // FIERY's theta in float32, as it builds it.
  return at::tensor({static_cast<float>(c), static_cast<float>(-s), static_cast<float>(tu), static_cast<float>(s),
                     static_cast<float>(c), static_cast<float>(tv)})
      .reshape({1, 2, 3});
}

}  // namespace

at::Tensor WarpBev(const at::Tensor& x, const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode,
                   WarpSampling sampling) {
  const bool batched = x.dim() == 4;
  at::Tensor input = batched ? x : x.unsqueeze(0);
  const int64_t n = input.size(0);
  at::Tensor theta = Theta(motion, grid, mode).to(input.scalar_type()).expand({n, 2, 3}).contiguous();
  at::Tensor flow_grid = at::affine_grid_generator(theta, input.sizes(), /*align_corners=*/false);
  // grid_sampler_2d interpolation: 0 bilinear, 1 nearest; padding 0 = zeros.
  const int64_t interp = sampling == WarpSampling::kNearest ? 1 : 0;
  at::Tensor out = at::grid_sampler_2d(input, flow_grid, interp, /*padding_mode=*/0,
                                       /*align_corners=*/false);
  return batched ? out : out.squeeze(0);
}

}  // namespace tbp::labels
