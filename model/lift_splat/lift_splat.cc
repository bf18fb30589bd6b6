#include "model/lift_splat/lift_splat.h"

#include <cmath>

namespace tbp::model {

int64_t LiftSplatConfig::depth_bins() const {
  if (!(depth_step > 0)) return 0;
  return std::lround((depth_max - depth_min) / depth_step);
}

Status ValidateLiftSplatConfig(const LiftSplatConfig& c) {
  TBP_RET_CHECK(c.in_channels > 0 && c.context_channels > 0,
                "lift-splat needs positive in_channels and context_channels, got " << c.in_channels << " and "
                                                                                   << c.context_channels);
  TBP_RET_CHECK(c.depth_step > 0, "lift-splat depth_step must be positive, got " << c.depth_step);
  // Depth 0 would put every bin's points on the camera centre.
  TBP_RET_CHECK(c.depth_min > 0, "lift-splat depth_min must be positive, got " << c.depth_min);
  TBP_RET_CHECK(c.depth_bins() >= 1, "lift-splat depth range [" << c.depth_min << ", " << c.depth_max << ") with step "
                                                                << c.depth_step << " has no bins");
  TBP_RET_CHECK(c.grid.x.resolution > 0 && c.grid.y.resolution > 0 && c.grid.rows() > 0 && c.grid.cols() > 0,
                "lift-splat BEV grid is empty (" << c.grid.rows() << " x " << c.grid.cols() << " cells)");
  TBP_RET_CHECK(c.z_max > c.z_min, "lift-splat z range [" << c.z_min << ", " << c.z_max << ") is empty");
  TBP_RET_CHECK(c.image_height > 0 && c.image_width > 0,
                "lift-splat image size must be positive, got " << c.image_height << " x " << c.image_width);
  return OkStatus();
}

LiftSplatImpl::LiftSplatImpl(const LiftSplatConfig& config) : config_(config) {
  const Status valid = ValidateLiftSplatConfig(config);
  TORCH_CHECK(valid.ok(), valid.message());
  depth_net = register_module("depth_net", torch::nn::Conv2d(torch::nn::Conv2dOptions(
                                               config.in_channels, config.depth_bins() + config.context_channels, 1)));
}

torch::Tensor LiftSplatImpl::DepthCentres(c10::Device device) const {
  const auto options = torch::TensorOptions().dtype(torch::kDouble).device(device);
  return config_.depth_min + torch::arange(config_.depth_bins(), options) * config_.depth_step;
}

torch::Tensor LiftSplatImpl::Frustum(int64_t h, int64_t w, c10::Device device) const {
  const int64_t d = config_.depth_bins();
  const auto options = torch::TensorOptions().dtype(torch::kDouble).device(device);
  // Feature pixel centres in image pixels (pixel k covers [k, k + 1)).
  const torch::Tensor u = (torch::arange(w, options) + 0.5) * (static_cast<double>(config_.image_width) / w);
  const torch::Tensor v = (torch::arange(h, options) + 0.5) * (static_cast<double>(config_.image_height) / h);
  const torch::Tensor dd = DepthCentres(device).view({d, 1, 1}).expand({d, h, w});
  const torch::Tensor uu = u.view({1, 1, w}).expand({d, h, w});
  const torch::Tensor vv = v.view({1, h, 1}).expand({d, h, w});
  return torch::stack({uu * dd, vv * dd, dd}, -1);
}

torch::Tensor LiftSplatImpl::forward(const torch::Tensor& feats, const torch::Tensor& intrinsics,
                                     const torch::Tensor& cam_to_bev) {
  TORCH_CHECK(feats.dim() == 5 && feats.size(2) == config_.in_channels, "LiftSplat: feats must be [B, N, ",
              config_.in_channels, ", h, w], got ", feats.sizes());
  const int64_t b = feats.size(0), n = feats.size(1), h = feats.size(3), w = feats.size(4);
  TORCH_CHECK(intrinsics.sizes() == torch::IntArrayRef({b, n, 3, 3}), "LiftSplat: intrinsics must be [", b, ", ", n,
              ", 3, 3], got ", intrinsics.sizes());
  TORCH_CHECK(cam_to_bev.sizes() == torch::IntArrayRef({b, n, 4, 4}), "LiftSplat: cam_to_bev must be [", b, ", ", n,
              ", 4, 4], got ", cam_to_bev.sizes());
  const geometry::BevGrid& grid = config_.grid;
  const int64_t d = config_.depth_bins(), c = config_.context_channels;
  const int64_t rows = grid.rows(), cols = grid.cols();
  const int64_t hw = h * w, p = d * hw;  // frustum points per camera, ordered (bin, row, column)
  // Made where the features are: on a GPU the geometry never round-trips through the host.
  const torch::Tensor frustum = Frustum(h, w, feats.device()).reshape({1, p, 3});
  // Geometry in float64 (global-scale translations), on the features' device: the calibration
  // may arrive on the host (the graph's nodes and the trainer keep it there), and moves once.
  const torch::Tensor intrinsics_here = intrinsics.to(feats.device(), torch::kDouble);
  const torch::Tensor cam_to_bev_here = cam_to_bev.to(feats.device(), torch::kDouble);

  // Rows: batch-major cells (b, x, y); columns: context channels.
  torch::Tensor bev = torch::zeros({b * rows * cols, c}, feats.options());
  for (int64_t cam = 0; cam < n; ++cam) {
    // R K^-1 (u d, v d, d) + t.
    const torch::Tensor k = intrinsics_here.select(1, cam);
    const torch::Tensor e = cam_to_bev_here.select(1, cam);
    const torch::Tensor m = torch::matmul(e.slice(1, 0, 3).slice(2, 0, 3), torch::linalg_inv(k));  // [B, 3, 3]
    const torch::Tensor points =
        torch::matmul(frustum, m.transpose(1, 2)) + e.slice(1, 0, 3).select(2, 3).unsqueeze(1);  // [B, P, 3]
    const torch::Tensor ix = torch::floor((points.select(2, 0) - grid.x.min) / grid.x.resolution).reshape(-1);
    const torch::Tensor iy = torch::floor((points.select(2, 1) - grid.y.min) / grid.y.resolution).reshape(-1);
    const torch::Tensor z = points.select(2, 2).reshape(-1);
    // NaN compares false, so degenerate points drop too.
    const torch::Tensor keep =
        (ix >= 0) & (ix < rows) & (iy >= 0) & (iy < cols) & (z >= config_.z_min) & (z < config_.z_max);
    const torch::Tensor kept = keep.nonzero().squeeze(1);  // into [B * P], ordered (b, bin, row, column)

    const torch::Tensor out = depth_net(feats.select(1, cam));              // [B, D + C, h, w]
    const torch::Tensor depth = out.slice(1, 0, d).softmax(1).reshape(-1);  // [B * P]
    const torch::Tensor context = out.slice(1, d, d + c).permute({0, 2, 3, 1}).reshape({b * hw, c});
    if (kept.numel() == 0) continue;
    const torch::Tensor batch = torch::div(kept, p, "floor");
    const torch::Tensor pixel = batch * hw + torch::remainder(kept, hw);
    const torch::Tensor cell =
        batch * (rows * cols) + (ix.index_select(0, kept) * cols + iy.index_select(0, kept)).to(torch::kLong);
    // The outer product depth x context, formed for the kept points only.
    const torch::Tensor values = depth.index_select(0, kept).unsqueeze(1) * context.index_select(0, pixel);
    bev.index_add_(0, cell, values);
  }
  return bev.view({b, rows, cols, c}).permute({0, 3, 1, 2}).contiguous();
}

}  // namespace tbp::model
