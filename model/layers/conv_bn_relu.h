// ConvBnRelu: Conv2d k x k (no bias, "same" padding k / 2, optional stride) -> BatchNorm2d
// (synchronised across ranks when training is distributed) -> ReLU; FIERY's ConvBlock and the
// block of MotionNet's STPN. Names: conv.weight, bn.{weight, bias, running_mean, running_var,
// num_batches_tracked}.
#pragma once

#include <torch/torch.h>

#include <array>
#include <cstdint>

#include "core/distributed/sync_batch_norm.h"

namespace tbp::layers {

class ConvBnReluImpl : public torch::nn::Module {
 public:
  ConvBnReluImpl(int64_t in_channels, int64_t out_channels, int64_t kernel = 3, std::array<int64_t, 2> stride = {1, 1});
  torch::Tensor forward(const torch::Tensor& x) { return torch::relu(bn(conv(x))); }

  torch::nn::Conv2d conv{nullptr};
  dist::SyncableBatchNorm2d bn{nullptr};
};
TORCH_MODULE(ConvBnRelu);

}  // namespace tbp::layers
