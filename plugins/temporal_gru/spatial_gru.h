// FIERY's future prediction (docs/model.md step 4): spatial-GRU blocks rolling the
// present state forward, each followed by Bottleneck residual blocks.
//
//   SpatialGRU        forward(x [B, T', C_in, X, Y], h0 [B, C_h, X, Y]) -> [B, T', C_h, X, Y],
//                     output t = Cell(x_t, output t-1), output -1 = h0.
//                     Cell:  u  = sigmoid(conv_update([x, h]))      (3x3, bias)
//                            r  = sigmoid(conv_reset([x, h]))       (3x3, bias)
//                            h~ = ReLU(BN(conv3x3([x, (1 - r) * h])))  (no bias)
//                            h' = (1 - u) * h + u * h~
//                     (1 - r), not r, as in FIERY's reference code.
//   Bottleneck        [B, C, X, Y] -> same: x + ReLU(BN(1x1 C/2->C (ReLU(BN(3x3 (ReLU(BN(1x1 C->C/2 x)))))))).
//   FuturePrediction  forward(x [B, T', C_latent, X, Y], h0 [B, C, X, Y]) -> [B, T', C, X, Y]:
//                     gru_blocks x [SpatialGRU (input C_latent for the first, then C; every
//                     block starts from the same h0, as FIERY does) -> res_layers x Bottleneck
//                     applied to every step].
//   Names             spatial_grus.{i}.{conv_update,conv_reset}.*, spatial_grus.{i}.conv_state_tilde.{conv,bn}.*,
//                     res_blocks.{i}.{j}.{conv_down_project,bn_down_project,conv,bn,conv_up_project,bn_up_project}.*
//   Concurrency       forward() in eval mode keeps no state: safe from several threads.
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"
#include "model/layers/conv_bn_relu.h"

#include <cstdint>

namespace tbp::plugins::gru {

class SpatialGRUImpl : public torch::nn::Module {
 public:
  SpatialGRUImpl(int64_t input_channels, int64_t hidden_channels);
  // One step: x [B, C_in, X, Y], h [B, C_h, X, Y] -> h' [B, C_h, X, Y].
  torch::Tensor Cell(const torch::Tensor& x, const torch::Tensor& h);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& h0);

  torch::nn::Conv2d conv_update{nullptr};
  torch::nn::Conv2d conv_reset{nullptr};
  layers::ConvBnRelu conv_state_tilde{nullptr};

 private:
  int64_t input_channels_, hidden_channels_;
};
TORCH_MODULE(SpatialGRU);

class BottleneckImpl : public torch::nn::Module {
 public:
  explicit BottleneckImpl(int64_t channels);  // channels >= 2
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d conv_down_project{nullptr}, conv{nullptr}, conv_up_project{nullptr};
  dist::SyncableBatchNorm2d bn_down_project{nullptr}, bn{nullptr}, bn_up_project{nullptr};
};
TORCH_MODULE(Bottleneck);

class FuturePredictionImpl : public torch::nn::Module {
 public:
  FuturePredictionImpl(int64_t latent_channels, int64_t channels, int64_t gru_blocks, int64_t res_layers);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& h0);

  torch::nn::ModuleList spatial_grus{nullptr};
  torch::nn::ModuleList res_blocks{nullptr};  // one Sequential of Bottlenecks per GRU block (may be empty)
};
TORCH_MODULE(FuturePrediction);

}  // namespace tbp::plugins::gru
