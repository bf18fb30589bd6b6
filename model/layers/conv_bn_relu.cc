#include "model/layers/conv_bn_relu.h"

namespace tbp::layers {

ConvBnReluImpl::ConvBnReluImpl(int64_t in_channels, int64_t out_channels, int64_t kernel,
                               std::array<int64_t, 2> stride) {
  conv = register_module("conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(in_channels, out_channels, kernel)
                                                       .stride({stride[0], stride[1]})
                                                       .padding(kernel / 2)
                                                       .bias(false)));
  bn = register_module("bn", dist::SyncableBatchNorm2d(out_channels));
}

}  // namespace tbp::layers
