#include "data/labels/bev_warp.h"

#include <ATen/ATen.h>

namespace tbp::labels {

at::Tensor WarpBev(const at::Tensor& x, const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode,
                   WarpSampling sampling) {
  const bool batched = x.dim() == 4;
  at::Tensor input = batched ? x : x.unsqueeze(0);
  const int64_t n = input.size(0);
  const WarpTheta t = BevWarpTheta(motion, grid, mode);
  // FIERY's theta in float32, as it builds it (BevWarpTheta's entries are float32 values).
  at::Tensor theta = at::tensor({static_cast<float>(t[0][0]), static_cast<float>(t[0][1]), static_cast<float>(t[0][2]),
                                 static_cast<float>(t[1][0]), static_cast<float>(t[1][1]), static_cast<float>(t[1][2])})
                         .reshape({1, 2, 3})
                         .to(input.device(), input.scalar_type())
                         .expand({n, 2, 3})
                         .contiguous();
  at::Tensor flow_grid = at::affine_grid_generator(theta, input.sizes(), /*align_corners=*/false);
  // grid_sampler_2d interpolation: 0 bilinear, 1 nearest; padding 0 = zeros.
  const int64_t interp = sampling == WarpSampling::kNearest ? 1 : 0;
  at::Tensor out = at::grid_sampler_2d(input, flow_grid, interp, /*padding_mode=*/0,
                                       /*align_corners=*/false);
  return batched ? out : out.squeeze(0);
}

}  // namespace tbp::labels
