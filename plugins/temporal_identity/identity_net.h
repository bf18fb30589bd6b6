// IdentityNet: the "no temporal model" baseline row: the present BEV, reduced to the state
// width by a 1x1 conv, repeated for every output time (states[t] = states[0]).
//
//   forward(bev_seq [B, T+1, C_bev, X, Y]) -> [B, T'+1, C_state, X, Y]
//   Names    reduce.weight, reduce.bias (checkpoint: temporal.reduce.*)
#pragma once

#include <torch/torch.h>

#include "model/temporal/temporal_model.h"

namespace tbp::plugins {

class IdentityNetImpl : public torch::nn::Module {
 public:
  explicit IdentityNetImpl(const model::TemporalShape& shape);
  torch::Tensor forward(const torch::Tensor& bev_seq);

 private:
  model::TemporalShape shape_;
  torch::nn::Conv2d reduce_{nullptr};
};

}  // namespace tbp::plugins
