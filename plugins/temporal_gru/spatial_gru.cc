#include "plugins/temporal_gru/spatial_gru.h"

#include <vector>

namespace tbp::plugins::gru {
namespace {

namespace nn = torch::nn;

nn::Conv2d Conv(int64_t in, int64_t out, int64_t kernel, bool bias) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).padding(kernel / 2).bias(bias));
}

}  // namespace

SpatialGRUImpl::SpatialGRUImpl(int64_t input_channels, int64_t hidden_channels)
    : input_channels_(input_channels), hidden_channels_(hidden_channels) {
  const int64_t both = input_channels + hidden_channels;
  conv_update = register_module("conv_update", Conv(both, hidden_channels, 3, /*bias=*/true));
  conv_reset = register_module("conv_reset", Conv(both, hidden_channels, 3, /*bias=*/true));
  conv_state_tilde = register_module("conv_state_tilde", layers::ConvBnRelu(both, hidden_channels, 3));
}

torch::Tensor SpatialGRUImpl::Cell(const torch::Tensor& x, const torch::Tensor& h) {
  const torch::Tensor xh = torch::cat({x, h}, 1);
  const torch::Tensor u = torch::sigmoid(conv_update(xh));
  const torch::Tensor r = torch::sigmoid(conv_reset(xh));
  const torch::Tensor h_tilde = conv_state_tilde(torch::cat({x, (1.0 - r) * h}, 1));
  return (1.0 - u) * h + u * h_tilde;
}

torch::Tensor SpatialGRUImpl::forward(const torch::Tensor& x, const torch::Tensor& h0) {
  TORCH_CHECK(x.dim() == 5 && x.size(2) == input_channels_, "SpatialGRU: x must be [B, T', ", input_channels_,
              ", X, Y], got ", x.sizes());
  TORCH_CHECK(h0.dim() == 4 && h0.size(1) == hidden_channels_ && h0.size(0) == x.size(0) && h0.size(2) == x.size(3) &&
                  h0.size(3) == x.size(4),
              "SpatialGRU: h0 must be [B, ", hidden_channels_, ", X, Y] matching x ", x.sizes(), ", got ", h0.sizes());
  std::vector<torch::Tensor> outputs;
  torch::Tensor h = h0;
  for (int64_t t = 0; t < x.size(1); ++t) {
    h = Cell(x.select(1, t), h);
    outputs.push_back(h);
  }
  return torch::stack(outputs, 1);
}

BottleneckImpl::BottleneckImpl(int64_t channels) {
  TORCH_CHECK(channels >= 2, "Bottleneck: needs channels >= 2, got ", channels);
  const int64_t mid = channels / 2;
  conv_down_project = register_module("conv_down_project", Conv(channels, mid, 1, false));
  bn_down_project = register_module("bn_down_project", dist::SyncableBatchNorm2d(mid));
  conv = register_module("conv", Conv(mid, mid, 3, false));
  bn = register_module("bn", dist::SyncableBatchNorm2d(mid));
  conv_up_project = register_module("conv_up_project", Conv(mid, channels, 1, false));
  bn_up_project = register_module("bn_up_project", dist::SyncableBatchNorm2d(channels));
}

torch::Tensor BottleneckImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = torch::relu(bn_down_project(conv_down_project(x)));
  y = torch::relu(bn(conv(y)));
  y = torch::relu(bn_up_project(conv_up_project(y)));
  return x + y;
}

FuturePredictionImpl::FuturePredictionImpl(int64_t latent_channels, int64_t channels, int64_t gru_blocks,
                                           int64_t res_layers) {
  TORCH_CHECK(gru_blocks >= 1 && res_layers >= 0, "FuturePrediction: needs gru_blocks >= 1 and res_layers >= 0, got ",
              gru_blocks, ", ", res_layers);
  spatial_grus = register_module("spatial_grus", nn::ModuleList());
  res_blocks = register_module("res_blocks", nn::ModuleList());
  for (int64_t i = 0; i < gru_blocks; ++i) {
    spatial_grus->push_back(SpatialGRU(i == 0 ? latent_channels : channels, channels));
    nn::Sequential res;
    for (int64_t j = 0; j < res_layers; ++j) res->push_back(Bottleneck(channels));
    res_blocks->push_back(res);
  }
}

torch::Tensor FuturePredictionImpl::forward(const torch::Tensor& x, const torch::Tensor& h0) {
  torch::Tensor y = x;
  for (size_t i = 0; i < spatial_grus->size(); ++i) {
    y = spatial_grus->at<SpatialGRUImpl>(i).forward(y, h0);  // [B, T', C, X, Y]
    nn::SequentialImpl& res = res_blocks->at<nn::SequentialImpl>(i);
    if (!res.is_empty()) {
      const auto sizes = y.sizes().vec();
      y = res.forward(y.flatten(0, 1)).view(sizes);
    }
  }
  return y;
}

}  // namespace tbp::plugins::gru
