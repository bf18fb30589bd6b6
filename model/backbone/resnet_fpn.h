// ResNetFpn: ResNet stages -> FPN levels, the image backbone + neck of TBP-Former (docs/model.md).
//
//   Input    [N, 3, H, W] float.
//   Output   FPN levels (num_levels tensors [N, out_channels, H/s, W/s], finest first);
//            e.g. paper (R101, C3..C5, 256, 4 levels) at 224x480: 28x60, 14x30, 7x15, 4x8.
//   Names    img_backbone.* (torchvision ResNet names) and img_neck.* (mmdet FPN names),
//            BEVFormer's checkpoint prefixes. Load torchvision ImageNet weights with
//            LoadTorchvisionResNet(*model->img_backbone, path).
//   Options  ResNetFpnOptions; the FPN's in_channels follow depth and stage_indices.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "model/backbone/fpn.h"
#include "model/backbone/resnet.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

struct ResNetFpnOptions {
  int depth = 101;                             // 18, 34, 50, 101
  std::vector<int> stage_indices = {1, 2, 3};  // ResNet stages feeding the FPN (1,2,3 = C3..C5)
  int64_t out_channels = 256;
  int num_levels = 4;          // FPN outputs; extras are 3x3 s2 convs on P_last
  int frozen_stages = 1;       // BEVFormer: stem + layer1 frozen
  bool norm_eval = true;       // BEVFormer: frozen BN
  bool stride_in_1x1 = false;  // true: caffe-style bottlenecks
  bool relu_before_extra_convs = true;
};

class ResNetFpnImpl : public torch::nn::Module {
 public:
  explicit ResNetFpnImpl(const ResNetFpnOptions& o) : options_(o) {
    ResNetOptions r;
    r.depth = o.depth;
    r.out_indices = o.stage_indices;
    r.frozen_stages = o.frozen_stages;
    r.norm_eval = o.norm_eval;
    r.stride_in_1x1 = o.stride_in_1x1;
    img_backbone = register_module("img_backbone", ResNet(r));
    FpnOptions f;
    f.in_channels = img_backbone->out_channels();
    f.out_channels = o.out_channels;
    f.num_outs = o.num_levels;
    f.extra_convs_on_output = true;
    f.relu_before_extra_convs = o.relu_before_extra_convs;
    img_neck = register_module("img_neck", Fpn(f));
  }
  std::vector<torch::Tensor> forward(const torch::Tensor& images) {
    return img_neck->forward(img_backbone->forward(images));
  }
  const ResNetFpnOptions& options() const { return options_; }

  ResNet img_backbone{nullptr};
  Fpn img_neck{nullptr};

 private:
  ResNetFpnOptions options_;
};
TORCH_MODULE(ResNetFpn);

}  // namespace tbp::model
