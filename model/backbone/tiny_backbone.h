// TinyBackbone: the 2-core `tiny` image backbone + neck (docs/model.md).
//
//   Input    [N, 3, H, W] float (normalised image), H and W multiples of 16.
//   Output   2 levels [N, out_channels, H/8, W/8] and [N, out_channels, H/16, W/16], finest
//            first (128x256 input, the tiny graph's: 16x32 and 8x16, 640 tokens per camera).
//   Layers   stem conv3x3 s2 3->16 + BN + ReLU; BasicBlock 16->32 s2; 32->64 s2 (level A);
//            64->64 s2 (level B); a 1x1 conv (with bias) per level to out_channels.
//   Names    stem.0 (conv) / stem.1 (bn), stage1..stage3 (ResNet BasicBlock names),
//            neck.0, neck.1.
//   Concurrency: forward() in eval mode is stateless.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "model/backbone/resnet.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

class TinyBackboneImpl : public torch::nn::Module {
 public:
  explicit TinyBackboneImpl(int64_t out_channels);
  std::vector<torch::Tensor> forward(const torch::Tensor& images);

  torch::nn::Sequential stem{nullptr};
  ResNetBlock stage1{nullptr}, stage2{nullptr}, stage3{nullptr};
  torch::nn::ModuleList neck{nullptr};
};
TORCH_MODULE(TinyBackbone);

}  // namespace tbp::model
