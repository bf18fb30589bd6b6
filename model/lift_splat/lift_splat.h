// LiftSplat: the 'Warp' ablation's per-frame BEV encoder (docs/model.md,
// docs/evaluation.md), lift-splat-shoot as FIERY uses it, as a plain LibTorch module.
//
//   Input    forward(feats [B, N, C_in, h, w], intrinsics [B, N, 3, 3], cam_to_bev [B, N, 4, 4]):
//            one feature level of N cameras, the intrinsics of the model input image
//            (image_height x image_width), and camera -> BEV-frame transforms.
//   Output   bev [B, C, X, Y] (C = context_channels, X x Y = grid rows x columns), in the
//            frame cam_to_bev maps into; dtype of feats.
//   Lift     depth_net (1x1 conv C_in -> D + C, with bias) per feature pixel; softmax over the
//            first D outputs gives a depth distribution, the other C are the context; their
//            outer product is the frustum volume [D, h, w, C] of one camera.
//   Depth    D = round((depth_max - depth_min) / depth_step) bins with depths
//            d_k = depth_min + k * depth_step: depth_max is exclusive, so the defaults
//            2, 50, 1 give FIERY's 48 bins at 2, 3, ..., 49 m.
//   Pixels   Intrinsics use the continuous image convention the resize/crop in
//            image_decode keeps (K scales with the image): image pixel k covers [k, k + 1),
//            its centre is k + 0.5. Feature pixel (r, c) is the centre of the image patch it
//            covers: u = (c + 0.5) * W / w, v = (r + 0.5) * H / h (W, H = image_width,
//            image_height). FIERY instead spreads linspace(0, W - 1, w); ours is the
//            geometrically exact one for a strided backbone.
//   Splat    point = cam_to_bev * (K^-1 (u d, v d, d), 1), in float64; cell row
//            floor((x - x_min) / res), column floor((y - y_min) / res) (geometry::BevGrid);
//            points outside the grid or with z outside [z_min, z_max) are dropped (FIERY's
//            trunc would put points just below the lower bound into cell 0; floor drops
//            them). The kept volume entries are sum-pooled with index_add_, so the output is
//            differentiable w.r.t. depth_net and feats (not w.r.t. the geometry).
//   Memory   one camera at a time, and the outer product only for kept points: at most
//            B * D * h * w * C values (paper: 48 * 28 * 60 * 64 floats = 20 MB a camera).
//   Names    depth_net.{weight,bias}.
//   Concurrency: forward() is stateless.
#pragma once

#include <torch/torch.h>

#include <cstdint>

#include "core/status.h"
#include "geometry/bev_grid.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

struct LiftSplatConfig {
  int64_t in_channels = 256;
  int64_t context_channels = 64;
  double depth_min = 2.0;
  double depth_max = 50.0;  // exclusive
  double depth_step = 1.0;
  geometry::BevGrid grid;
  double z_min = -10.0;  // kept: z_min <= z < z_max, in the BEV frame
  double z_max = 10.0;
  int64_t image_height = 224;  // the image the intrinsics refer to
  int64_t image_width = 480;

  int64_t depth_bins() const;
};

// Rejects what forward() cannot work with (no bins, empty grid, non-positive sizes...).
Status ValidateLiftSplatConfig(const LiftSplatConfig& config);

class LiftSplatImpl : public torch::nn::Module {
 public:
  // `config` must pass ValidateLiftSplatConfig (checked again; throws c10::Error).
  explicit LiftSplatImpl(const LiftSplatConfig& config);

  torch::Tensor forward(const torch::Tensor& feats, const torch::Tensor& intrinsics, const torch::Tensor& cam_to_bev);

  // The bin depths d_k, float64 [D], on `device` (forward asks for its features' device).
  torch::Tensor DepthCentres(c10::Device device = torch::kCPU) const;
  // Frustum of an h x w feature map: float64 [D, h, w, 3] holding (u d, v d, d), on `device`.
  torch::Tensor Frustum(int64_t h, int64_t w, c10::Device device = torch::kCPU) const;
  const LiftSplatConfig& config() const { return config_; }

  torch::nn::Conv2d depth_net{nullptr};

 private:
  LiftSplatConfig config_;
};
TORCH_MODULE(LiftSplat);

}  // namespace tbp::model
