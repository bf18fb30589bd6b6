#include "small_conv_net.h"

namespace tbp::example {

namespace nn = torch::nn;

SmallConvNetImpl::SmallConvNetImpl(const stages::TemporalShape& shape, int64_t hidden_channels, int64_t layers)
    : shape_(shape) {
  TORCH_CHECK(hidden_channels > 0 && layers > 0, "SmallConvNet needs hidden_channels > 0 and layers > 0, got ",
              hidden_channels, " and ", layers);
  hidden_ = register_module("hidden", nn::Sequential());
  int64_t in = shape.past_frames * shape.bev_channels;
  for (int64_t i = 0; i < layers; ++i) {
    hidden_->push_back(nn::Conv2d(nn::Conv2dOptions(in, hidden_channels, 3).padding(1)));
    hidden_->push_back(nn::ReLU());
    in = hidden_channels;
  }
  out_ = register_module("out", nn::Conv2d(nn::Conv2dOptions(in, (shape.future_frames + 1) * shape.state_channels, 1)));
}

torch::Tensor SmallConvNetImpl::forward(const torch::Tensor& bev_seq) {
  TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(1) == shape_.past_frames && bev_seq.size(2) == shape_.bev_channels,
              "SmallConvTemporalModel: bev_seq must be [B, ", shape_.past_frames, ", ", shape_.bev_channels,
              ", X, Y], got ", bev_seq.sizes());
  const int64_t b = bev_seq.size(0), x = bev_seq.size(3), y = bev_seq.size(4);
  const torch::Tensor stacked = bev_seq.reshape({b, shape_.past_frames * shape_.bev_channels, x, y});
  return out_(hidden_->forward(stacked)).reshape({b, shape_.future_frames + 1, shape_.state_channels, x, y});
}

}  // namespace tbp::example
