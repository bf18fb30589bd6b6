// ResNet-18/34/50/101 (torchvision layout) as a plain LibTorch module.
//
//   Input    [N, 3, H, W] float (normalised image; no padding is added: H, W should be
//            multiples of 32 for the usual stride-32 pyramid).
//   Output   forward(): the stage outputs named by ResNetOptions::out_indices, in order;
//            stage i (0..3) = layer{i+1}, stride 4 * 2^i, channels ResNetStageChannels().
//   Names    parameters AND buffers are torchvision's exactly: conv1, bn1, layer1.0.conv1,
//            layer1.0.bn1, ..., layer2.0.downsample.0 (conv) / .1 (bn), BatchNorm's
//            running_mean / running_var / num_batches_tracked. There is NO `fc` (and no
//            avgpool): a backbone never uses it. LoadTorchvisionResNet() skips the file's
//            fc.weight / fc.bias on purpose (model/backbone/state_dict_io.h).
//   Style    torchvision "pytorch" style (stride on the 3x3 conv of a bottleneck, ResNet
//            v1.5). stride_in_1x1 = true gives the caffe/mmdet "caffe" style (stride on
//            the first 1x1), which BEVFormer's R101-DCN checkpoint uses; names are the same.
//   Training frozen_stages = k >= 0 freezes the stem (conv1, bn1) and layer1..layerk:
//            requires_grad = false and kept in eval mode by train(). norm_eval = true keeps
//            every BatchNorm in eval mode (running statistics used and never updated) even
//            in train(); BN affine parameters stay trainable unless frozen.
//   Concurrency: forward() in eval mode is safe from several threads (no state changes).
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"
#include "model/names/model_namespace.h"

#include <vector>

namespace tbp::model {

struct ResNetOptions {
  int depth = 50;                            // 18, 34, 50 or 101
  std::vector<int> out_indices = {1, 2, 3};  // stages returned by forward(): 1,2,3 = C3,C4,C5
  int frozen_stages = -1;                    // -1: nothing frozen; 0: stem; k: stem + layer1..k
  bool norm_eval = false;                    // BatchNorm stays in eval mode in train()
  bool stride_in_1x1 = false;                // caffe-style bottleneck (ignored for 18/34)
};

// Output channels of stage i (0..3) for a depth: 64/128/256/512 (18, 34), x4 for 50, 101.
// Throws c10::Error for an unsupported depth or index.
int ResNetStageChannels(int depth, int stage_index);

// One residual block: BasicBlock (two 3x3) or Bottleneck (1x1, 3x3, 1x1; expansion 4).
// Members registered under their own names: conv1 bn1 conv2 bn2 [conv3 bn3] [downsample].
class ResNetBlockImpl : public torch::nn::Module {
 public:
  ResNetBlockImpl(bool bottleneck, int in_channels, int planes, int stride, bool stride_in_1x1);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  dist::SyncableBatchNorm2d bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  torch::nn::Sequential downsample{nullptr};  // 0: 1x1 conv, 1: BatchNorm; null if identity

 private:
  bool bottleneck_;
};
TORCH_MODULE(ResNetBlock);

class ResNetImpl : public torch::nn::Module {
 public:
  explicit ResNetImpl(const ResNetOptions& options);

  // The stages in options().out_indices, in that order.
  std::vector<torch::Tensor> forward(const torch::Tensor& images);

  // Module::train, then re-applies frozen_stages / norm_eval.
  void train(bool on = true) override;

  const ResNetOptions& options() const { return options_; }
  // Channels of each returned output (same order as forward()).
  std::vector<int64_t> out_channels() const;

  torch::nn::Conv2d conv1{nullptr};
  dist::SyncableBatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};

 private:
  void ApplyFreezing();
  ResNetOptions options_;
};
TORCH_MODULE(ResNet);

}  // namespace tbp::model
