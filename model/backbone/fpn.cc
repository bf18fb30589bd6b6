#include "model/backbone/fpn.h"

namespace tbp::model {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

FpnConvImpl::FpnConvImpl(int64_t in, int64_t out, int kernel, int stride) {
  conv = register_module("conv",
                         nn::Conv2d(nn::Conv2dOptions(in, out, kernel).stride(stride).padding(kernel / 2).bias(true)));
}

FpnImpl::FpnImpl(const FpnOptions& options) : options_(options) {
  const int levels = static_cast<int>(options.in_channels.size());
  TORCH_CHECK(levels >= 1, "Fpn needs at least one input level");
  TORCH_CHECK(options.num_outs >= levels, "Fpn num_outs (", options.num_outs, ") must be >= the number of inputs (",
              levels, ")");
  TORCH_CHECK(options.out_channels > 0, "Fpn out_channels must be positive");
  lateral_convs = register_module("lateral_convs", nn::ModuleList());
  fpn_convs = register_module("fpn_convs", nn::ModuleList());
  for (int i = 0; i < levels; ++i) {
    lateral_convs->push_back(FpnConv(options.in_channels[i], options.out_channels, 1, 1));
    fpn_convs->push_back(FpnConv(options.out_channels, options.out_channels, 3, 1));
  }
  if (options.extra_convs_on_output) {
    for (int j = levels; j < options.num_outs; ++j) {
      fpn_convs->push_back(FpnConv(options.out_channels, options.out_channels, 3, 2));
    }
  }
}

std::vector<torch::Tensor> FpnImpl::forward(const std::vector<torch::Tensor>& feats) {
  const size_t levels = lateral_convs->size();
  TORCH_CHECK(feats.size() == levels, "Fpn expects ", levels, " input levels, got ", feats.size());
  std::vector<torch::Tensor> laterals(levels);
  for (size_t i = 0; i < levels; ++i) {
    laterals[i] = lateral_convs->at<FpnConvImpl>(i).forward(feats[i]);
  }
  // Top-down: out-of-place adds so that autograd sees a plain graph.
  for (size_t i = levels - 1; i > 0; --i) {
    auto up =
        F::interpolate(laterals[i], F::InterpolateFuncOptions()
                                        .size(std::vector<int64_t>{laterals[i - 1].size(2), laterals[i - 1].size(3)})
                                        .mode(torch::kNearest));
    laterals[i - 1] = laterals[i - 1] + up;
  }
  std::vector<torch::Tensor> outs;
  outs.reserve(options_.num_outs);
  for (size_t i = 0; i < levels; ++i) outs.push_back(fpn_convs->at<FpnConvImpl>(i).forward(laterals[i]));
  for (size_t j = levels; j < static_cast<size_t>(options_.num_outs); ++j) {
    if (!options_.extra_convs_on_output) {
      outs.push_back(torch::max_pool2d(outs.back(), 1, 2));
      continue;
    }
    torch::Tensor src = outs.back();
    if (j > levels && options_.relu_before_extra_convs) src = torch::relu(src);
    outs.push_back(fpn_convs->at<FpnConvImpl>(j).forward(src));
  }
  return outs;
}

}  // namespace tbp::model
