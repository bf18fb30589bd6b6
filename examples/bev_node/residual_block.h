// BevResidualBlock: a residual 3x3 conv block on BEV maps,
//   bev + project(relu(expand(bev))),  expand: C -> hidden, project: hidden -> C.
// `project` starts at zero, so the block starts as the identity: inserted into a graph it
// changes nothing until it trains.
//
//   forward(bev [L, C, X, Y]) -> [L, C, X, Y]
//   Names   expand.weight/bias, project.weight/bias (checkpoint: bev_residual.*)
#pragma once

#include <torch/torch.h>

namespace tbp::example {

class BevResidualBlockImpl : public torch::nn::Module {
 public:
  BevResidualBlockImpl(int64_t channels, int64_t hidden_channels);
  torch::Tensor forward(const torch::Tensor& bev);

 private:
  torch::nn::Conv2d expand_{nullptr}, project_{nullptr};
};

}  // namespace tbp::example
