// SmallConvNet: a deliberately small temporal model. The T+1 past BEV maps are stacked along
// channels, a few 3x3 convolutions with ReLU mix them, and a 1x1 convolution predicts every
// output state at once.
//
//   forward(bev_seq [B, T+1, C_bev, X, Y]) -> states [B, T'+1, C_state, X, Y], index 0 = present
//   Names   hidden.<i>.weight/bias, out.weight/bias (checkpoint: temporal.*)
#pragma once

#include <torch/torch.h>

#include "model/temporal/temporal_model.h"

namespace tbp::example {

class SmallConvNetImpl : public torch::nn::Module {
 public:
  SmallConvNetImpl(const stages::TemporalShape& shape, int64_t hidden_channels, int64_t layers);
  torch::Tensor forward(const torch::Tensor& bev_seq);

 private:
  stages::TemporalShape shape_;
  torch::nn::Sequential hidden_{nullptr};
  torch::nn::Conv2d out_{nullptr};
};

}  // namespace tbp::example
