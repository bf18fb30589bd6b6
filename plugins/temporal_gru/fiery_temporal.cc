#include "plugins/temporal_gru/fiery_temporal.h"

#include <algorithm>
#include <vector>

namespace tbp::plugins::gru {
namespace {

namespace nn = torch::nn;

nn::Conv3d Conv3dNoBias(int64_t in, int64_t out, std::array<int64_t, 3> kernel) {
  return nn::Conv3d(nn::Conv3dOptions(in, out, {kernel[0], kernel[1], kernel[2]}).bias(false));
}

}  // namespace

Conv1x1x1NormActImpl::Conv1x1x1NormActImpl(int64_t in_channels, int64_t out_channels) {
  conv = register_module("conv", Conv3dNoBias(in_channels, out_channels, {1, 1, 1}));
  bn = register_module("bn", dist::SyncableBatchNorm3d(out_channels));
}

torch::Tensor Conv1x1x1NormActImpl::forward(const torch::Tensor& x) { return torch::relu(bn(conv(x))); }

CausalConv3dImpl::CausalConv3dImpl(int64_t in_channels, int64_t out_channels, std::array<int64_t, 3> kernel)
    : kernel_(kernel) {
  TORCH_CHECK(kernel[1] % 2 == 1 && kernel[2] % 2 == 1, "CausalConv3d: spatial kernel must be odd");
  conv = register_module("conv", Conv3dNoBias(in_channels, out_channels, kernel));
  bn = register_module("bn", dist::SyncableBatchNorm3d(out_channels));
}

torch::Tensor CausalConv3dImpl::forward(const torch::Tensor& x) {
  const int64_t pt = kernel_[0] - 1, ph = (kernel_[1] - 1) / 2, pw = (kernel_[2] - 1) / 2;
  // Pad order is last dim first: (Y left, Y right, X left, X right, T left, T right = 0).
  const torch::Tensor padded = torch::constant_pad_nd(x, {pw, pw, ph, ph, pt, 0}, 0);
  return torch::relu(bn(conv(padded)));
}

torch::Tensor CausalSpatioTemporalMean(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 5, "CausalSpatioTemporalMean: expected [B, C, T, X, Y], got ", x.sizes());
  const torch::Tensor frame_mean = x.mean({3, 4}, /*keepdim=*/true);  // [B, C, T, 1, 1]
  // Window 2 over time with one padded step on each side; count_include_pad=false makes
  // t = 0 the mean of frame 0 alone. The extra output step (frame T-1 with the right pad)
  // would look past the present window and is dropped, as FIERY does.
  const torch::Tensor pooled = torch::avg_pool3d(frame_mean, {2, 1, 1}, {1, 1, 1}, {1, 0, 0},
                                                 /*ceil_mode=*/false, /*count_include_pad=*/false);
  return pooled.slice(2, 0, x.size(2));
}

SpatioTemporalPyramidPoolingImpl::SpatioTemporalPyramidPoolingImpl(int64_t in_channels, int64_t reduction_channels) {
  conv = register_module("conv", Conv1x1x1NormAct(in_channels, reduction_channels));
}

torch::Tensor SpatioTemporalPyramidPoolingImpl::forward(const torch::Tensor& x) {
  const torch::Tensor pooled = conv(CausalSpatioTemporalMean(x));  // [B, r, T, 1, 1]
  return pooled.expand({-1, -1, -1, x.size(3), x.size(4)});
}

TemporalBlockImpl::TemporalBlockImpl(int64_t in_channels, int64_t out_channels, bool pyramid_pooling) {
  TORCH_CHECK(in_channels >= 2 && out_channels >= 1, "TemporalBlock: needs in_channels >= 2, got ", in_channels, " -> ",
              out_channels);
  const int64_t half = in_channels / 2;
  paths = register_module("paths", nn::ModuleList());
  for (const std::array<int64_t, 3> kernel : {std::array<int64_t, 3>{2, 3, 3}, std::array<int64_t, 3>{1, 3, 3}}) {
    paths->push_back(nn::Sequential(Conv1x1x1NormAct(in_channels, half), CausalConv3d(half, half, kernel)));
  }
  paths->push_back(nn::Sequential(Conv1x1x1NormAct(in_channels, half)));
  int64_t aggregated = 3 * half;
  if (pyramid_pooling) {
    // FIERY: half // 3; at least 1 so that small test widths keep the branch.
    const int64_t reduction = std::max<int64_t>(1, half / 3);
    pyramid = register_module("pyramid", SpatioTemporalPyramidPooling(in_channels, reduction));
    aggregated += reduction;
  }
  aggregation = register_module("aggregation", Conv1x1x1NormAct(aggregated, out_channels));
  if (in_channels != out_channels) {
    projection = register_module("projection", nn::Sequential(Conv3dNoBias(in_channels, out_channels, {1, 1, 1}),
                                                              dist::SyncableBatchNorm3d(out_channels)));
  }
}

torch::Tensor TemporalBlockImpl::forward(const torch::Tensor& x) {
  std::vector<torch::Tensor> parts;
  for (const auto& path : *paths) parts.push_back(path->as<nn::Sequential>()->forward(x));
  if (pyramid) parts.push_back(pyramid(x));
  const torch::Tensor residual = aggregation(torch::cat(parts, 1));
  return (projection ? projection->forward(x) : x) + residual;
}

FieryTemporalImpl::FieryTemporalImpl(int64_t bev_channels, int64_t state_channels, int64_t num_blocks,
                                     bool pyramid_pooling)
    : bev_channels_(bev_channels) {
  TORCH_CHECK(num_blocks >= 0, "FieryTemporal: num_blocks must be >= 0, got ", num_blocks);
  reduce = register_module("reduce", nn::Conv2d(nn::Conv2dOptions(bev_channels, state_channels, 1)));
  blocks = register_module("blocks", nn::ModuleList());
  for (int64_t i = 0; i < num_blocks; ++i)
    blocks->push_back(TemporalBlock(state_channels, state_channels, pyramid_pooling));
}

torch::Tensor FieryTemporalImpl::ForwardAllTimes(const torch::Tensor& bev_seq) {
  TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(2) == bev_channels_, "FieryTemporal: bev_seq must be [B, T+1, ",
              bev_channels_, ", X, Y], got ", bev_seq.sizes());
  const int64_t b = bev_seq.size(0), t = bev_seq.size(1);
  torch::Tensor x = reduce(bev_seq.flatten(0, 1));  // [B*(T+1), C, X, Y]
  x = x.view({b, t, x.size(1), x.size(2), x.size(3)}).permute({0, 2, 1, 3, 4});
  for (const auto& block : *blocks) x = block->as<TemporalBlockImpl>()->forward(x);
  return x;
}

torch::Tensor FieryTemporalImpl::forward(const torch::Tensor& bev_seq) {
  const torch::Tensor all = ForwardAllTimes(bev_seq);
  return all.select(2, all.size(2) - 1).contiguous();
}

}  // namespace tbp::plugins::gru
