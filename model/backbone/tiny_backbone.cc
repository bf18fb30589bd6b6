#include "model/backbone/tiny_backbone.h"

#include "core/distributed/sync_batch_norm.h"

namespace tbp::model {

namespace nn = torch::nn;

TinyBackboneImpl::TinyBackboneImpl(int64_t out_channels) {
  stem =
      register_module("stem", nn::Sequential(nn::Conv2d(nn::Conv2dOptions(3, 16, 3).stride(2).padding(1).bias(false)),
                                             dist::SyncableBatchNorm2d(16), nn::ReLU()));
  stage1 = register_module("stage1", ResNetBlock(false, 16, 32, 2, false));
  stage2 = register_module("stage2", ResNetBlock(false, 32, 64, 2, false));
  stage3 = register_module("stage3", ResNetBlock(false, 64, 64, 2, false));
  neck = register_module("neck", nn::ModuleList(nn::Conv2d(nn::Conv2dOptions(64, out_channels, 1)),
                                                nn::Conv2d(nn::Conv2dOptions(64, out_channels, 1))));
}

std::vector<torch::Tensor> TinyBackboneImpl::forward(const torch::Tensor& images) {
  TORCH_CHECK(images.dim() == 4 && images.size(1) == 3, "TinyBackbone: images must be [N, 3, H, W], got ",
              images.sizes());
  const torch::Tensor a = stage2(stage1(stem->forward(images)));
  const torch::Tensor b = stage3(a);
  return {neck[0]->as<nn::Conv2d>()->forward(a), neck[1]->as<nn::Conv2d>()->forward(b)};
}

}  // namespace tbp::model
