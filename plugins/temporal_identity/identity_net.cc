#include "plugins/temporal_identity/identity_net.h"

namespace tbp::plugins {

IdentityNetImpl::IdentityNetImpl(const model::TemporalShape& shape) : shape_(shape) {
  reduce_ = register_module("reduce",
                            torch::nn::Conv2d(torch::nn::Conv2dOptions(shape.bev_channels, shape.state_channels, 1)));
}

torch::Tensor IdentityNetImpl::forward(const torch::Tensor& bev_seq) {
  TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(2) == shape_.bev_channels,
              "IdentityTemporalModel: bev_seq must be [B, T+1, ", shape_.bev_channels, ", X, Y], got ",
              bev_seq.sizes());
  const torch::Tensor present = reduce_(bev_seq.select(1, bev_seq.size(1) - 1));  // [B, C_state, X, Y]
  return present.unsqueeze(1).expand({-1, shape_.future_frames + 1, -1, -1, -1}).contiguous();
}

}  // namespace tbp::plugins
