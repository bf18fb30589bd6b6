// FIERY's temporal model (docs/model.md steps 1-2): per-frame 1x1 reduction, then
// causal TemporalBlocks over the past frames; the present time is the state s0.
//
//   FieryTemporal  forward(bev_seq [B, T+1, C_bev, X, Y] oldest -> present)
//                    -> s0 [B, C_state, X, Y] (the present time after the blocks)
//                  ForwardAllTimes(bev_seq) -> [B, C_state, T+1, X, Y] (channels-first 3-D)
//   TemporalBlock  [B, C_in, T, X, Y] -> [B, C_out, T, X, Y]; three paths on C_in/2 channels
//                  ({1x1x1 -> causal (2,3,3)}, {1x1x1 -> causal (1,3,3)}, {1x1x1}), plus the
//                  pyramid pooling branch, concatenated, 1x1x1 aggregation, residual (1x1x1
//                  projection + BN when C_in != C_out).
//   Causality      every layer is causal in time: output time t depends on input times <= t
//                  only (time is zero-padded on the left; pooling windows end at t). This holds
//                  exactly in eval mode; in train mode BatchNorm's batch statistics mix times.
//   Pyramid pool   FIERY pools with AvgPool3d kernel (2, X, Y), stride (1, X, Y), time padding
//                  1, count_include_pad=false, drops the last (right-padded) step, then
//                  1x1x1 -> C_in/2/3 channels and bilinear-upsamples the 1x1 map back to X, Y.
//                  Here the spatial part is a global mean over X, Y followed by AvgPool3d
//                  (2, 1, 1) with the same padding rule: the same numbers (every frame has X*Y
//                  cells), but no grid size is baked into the module, so any X, Y works (50x50,
//                  13x10, ...). Upsampling a 1x1 map bilinearly (align_corners=false) is a
//                  constant, so it is a broadcast.
//   Names          reduce.*, blocks.{i}.paths.{0,1}.{0,1}.{conv,bn}.*, blocks.{i}.paths.2.0.*,
//                  blocks.{i}.pyramid.conv.*, blocks.{i}.aggregation.*, [blocks.{i}.projection.*]
//   Concurrency    forward() in eval mode keeps no state: safe from several threads.
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"

#include <array>
#include <cstdint>

namespace tbp::plugins::gru {

// Conv3d 1x1x1 (no bias) -> BatchNorm3d -> ReLU (FIERY's conv_1x1x1_norm_activated).
class Conv1x1x1NormActImpl : public torch::nn::Module {
 public:
  Conv1x1x1NormActImpl(int64_t in_channels, int64_t out_channels);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv3d conv{nullptr};
  dist::SyncableBatchNorm3d bn{nullptr};
};
TORCH_MODULE(Conv1x1x1NormAct);

// Causal 3-D conv: zero-pads time by (kt - 1) on the left only and space by (k - 1) / 2 on
// both sides, conv (no bias) -> BatchNorm3d -> ReLU. [B, C_in, T, X, Y] -> [B, C_out, T, X, Y].
class CausalConv3dImpl : public torch::nn::Module {
 public:
  CausalConv3dImpl(int64_t in_channels, int64_t out_channels, std::array<int64_t, 3> kernel);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv3d conv{nullptr};
  dist::SyncableBatchNorm3d bn{nullptr};

 private:
  std::array<int64_t, 3> kernel_;
};
TORCH_MODULE(CausalConv3d);

// The pooled statistic of the pyramid branch: [B, C, T, X, Y] -> [B, C, T, 1, 1], at time t
// the mean over all cells of frames max(0, t-1) .. t (FIERY's AvgPool3d (2, X, Y) with
// count_include_pad=false and the right-padded step dropped).
torch::Tensor CausalSpatioTemporalMean(const torch::Tensor& x);

// One pyramid level (FIERY uses one: (2, X, Y)): the causal mean above, 1x1x1 conv-BN-ReLU
// to `reduction_channels`, broadcast back to X, Y. [B, C_in, T, X, Y] -> [B, r, T, X, Y].
class SpatioTemporalPyramidPoolingImpl : public torch::nn::Module {
 public:
  SpatioTemporalPyramidPoolingImpl(int64_t in_channels, int64_t reduction_channels);
  torch::Tensor forward(const torch::Tensor& x);

  Conv1x1x1NormAct conv{nullptr};
};
TORCH_MODULE(SpatioTemporalPyramidPooling);

class TemporalBlockImpl : public torch::nn::Module {
 public:
  // in_channels >= 2. The pyramid branch has max(1, (in_channels / 2) / 3) channels.
  TemporalBlockImpl(int64_t in_channels, int64_t out_channels, bool pyramid_pooling);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::ModuleList paths{nullptr};           // three Sequentials: causal (2,3,3), causal (1,3,3), 1x1x1
  SpatioTemporalPyramidPooling pyramid{nullptr};  // null when pyramid pooling is off
  Conv1x1x1NormAct aggregation{nullptr};
  torch::nn::Sequential projection{nullptr};  // 0: Conv3d 1x1x1, 1: BatchNorm3d; null if C_in == C_out
};
TORCH_MODULE(TemporalBlock);

class FieryTemporalImpl : public torch::nn::Module {
 public:
  // num_blocks >= 0 TemporalBlocks of state_channels -> state_channels (FIERY:
  // receptive_field - 1 = T of them).
  FieryTemporalImpl(int64_t bev_channels, int64_t state_channels, int64_t num_blocks, bool pyramid_pooling);
  torch::Tensor forward(const torch::Tensor& bev_seq);
  torch::Tensor ForwardAllTimes(const torch::Tensor& bev_seq);

  torch::nn::Conv2d reduce{nullptr};  // per frame, 1x1 C_bev -> C_state (with bias)
  torch::nn::ModuleList blocks{nullptr};

 private:
  int64_t bev_channels_;
};
TORCH_MODULE(FieryTemporal);

}  // namespace tbp::plugins::gru
