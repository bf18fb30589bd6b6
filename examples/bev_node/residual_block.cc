#include "residual_block.h"

namespace tbp::example {

BevResidualBlockImpl::BevResidualBlockImpl(int64_t channels, int64_t hidden_channels) {
  TORCH_CHECK(channels > 0 && hidden_channels > 0,
              "BevResidualBlock: channels and hidden_channels must be positive, got ", channels, " and ",
              hidden_channels);
  expand_ =
      register_module("expand", torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, hidden_channels, 3).padding(1)));
  project_ =
      register_module("project", torch::nn::Conv2d(torch::nn::Conv2dOptions(hidden_channels, channels, 3).padding(1)));
  torch::NoGradGuard no_grad;
  project_->weight.zero_();
  project_->bias.zero_();
}

torch::Tensor BevResidualBlockImpl::forward(const torch::Tensor& bev) {
  return bev + project_->forward(torch::relu(expand_->forward(bev)));
}

}  // namespace tbp::example
