// Fpn: mmdet/BEVFormer's FPN neck as a plain LibTorch module.
//
//   Input    forward(feats): feats[i] is [N, in_channels[i], H_i, W_i], finest first, each
//            level half the previous one's size (e.g. C3, C4, C5 of a ResNet).
//   Output   num_outs tensors [N, out_channels, h_l, w_l], finest first:
//            P_i = fpn_convs[i](L_i), L_i = lateral_convs[i](feats[i]) + nearest-upsample(L_{i+1}
//            to feats[i]'s size) (top-down, coarsest first); then num_outs - len(feats) extra
//            levels, each a 3x3 stride-2 conv (padding 1) on the previous output.
//   Extras   Exactly mmdet's FPN(add_extra_convs='on_output', relu_before_extra_convs=...):
//            the FIRST extra conv takes the last P output as is; relu_before_extra_convs adds
//            a ReLU in front of the SECOND and later extra convs only (mmdet's code; with
//            BEVFormer-base's 3 inputs and num_outs 4 the ReLU flag therefore changes
//            nothing). With extra_convs_on_output = false the extra levels are
//            max_pool2d(kernel 1, stride 2) of the previous level, with no parameters.
//   Names    mmdet's ConvModule layout, so BEVFormer's img_neck.* keys load:
//            lateral_convs.<i>.conv.{weight,bias}, fpn_convs.<j>.conv.{weight,bias}; the
//            extra convs continue fpn_convs after the per-input ones. All convs have a bias
//            and no norm / activation (mmdet's FPN defaults), default LibTorch init.
//   Concurrency: forward() is stateless.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "model/names/model_namespace.h"

namespace tbp::model {

struct FpnOptions {
  std::vector<int64_t> in_channels;  // per input level, finest first
  int64_t out_channels = 256;
  int num_outs = 4;                     // >= in_channels.size()
  bool extra_convs_on_output = true;    // false: extra levels by stride-2 max pooling
  bool relu_before_extra_convs = true;  // mmdet meaning: before the 2nd and later extras
};

// mmdet's ConvModule without norm/activation: one member `conv`, so keys read "...conv.weight".
class FpnConvImpl : public torch::nn::Module {
 public:
  FpnConvImpl(int64_t in, int64_t out, int kernel, int stride);
  torch::Tensor forward(const torch::Tensor& x) { return conv(x); }
  torch::nn::Conv2d conv{nullptr};
};
TORCH_MODULE(FpnConv);

class FpnImpl : public torch::nn::Module {
 public:
  explicit FpnImpl(const FpnOptions& options);
  std::vector<torch::Tensor> forward(const std::vector<torch::Tensor>& feats);
  const FpnOptions& options() const { return options_; }

  torch::nn::ModuleList lateral_convs{nullptr};
  torch::nn::ModuleList fpn_convs{nullptr};

 private:
  FpnOptions options_;
};
TORCH_MODULE(Fpn);

}  // namespace tbp::model
