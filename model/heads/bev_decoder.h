// The BEV output heads and the HD-map head as plain LibTorch modules (docs/model.md).
//
//   FieryDecoder  (paper) per state [B', C_in, X, Y]: first_conv 7x7 s2 C_in->64 + BN + ReLU
//                 (X/2), ResNet-18 layer1 (64, X/2), layer2 (128, X/4), layer3 (256, X/8);
//                 UpsamplingAdd 256->128 + layer2's output, 128->64 + layer1's output,
//                 64->C_in + the input itself; then four heads conv3x3 C_in->C_in (no bias)
//                 + BN + ReLU + conv1x1 (bias). ~3.17 M parameters for C_in = 64.
//   TinyHeads     (tiny) per state: one shared conv3x3 C_in->hidden + BN + ReLU, then four
//                 conv1x1 heads (bias).
//   BevHeads      picks one of the two from HeadsOptions and folds time into the batch:
//                 [B, T'+1, C, X, Y] -> each output [B, T'+1, k, X, Y].
//   HdMapHead     present BEV [B, C_bev, X, Y] -> map_feat [B, C_map, X, Y] (conv3x3 no bias +
//                 BN + ReLU: the map prior) and logits [B, n_map, X, Y] (conv1x1 with bias).
//   Outputs       RAW values: segmentation logits (k=2: background, vehicle), centerness logit
//                 (k=1), offset (k=2) and flow (k=2) in cells. Softmax / sigmoid are the
//                 consumer's job (HeadsNode, MapHeadNode, the losses).
//   Sizes         any X, Y >= 1: where a stride-2 stage rounds an odd size up, UpsamplingAdd
//                 resizes to its skip's exact size, so outputs are always X x Y.
//   Names         (state_dict keys; checkpoints store them under the "heads." / "map_head." part)
//     FieryDecoder  first_conv, bn1, layer{1,2,3}.{0,1}.{conv1,bn1,conv2,bn2}[.downsample.{0,1}]
//                   (torchvision ResNet-18 names), up3_skip / up2_skip / up1_skip .{conv,bn},
//                   {segmentation,instance_center,instance_offset,instance_future}_head.
//                   {0: conv3x3, 1: BN, 3: conv1x1}  (FIERY's head names; future = flow)
//     TinyHeads     shared.{0: conv3x3, 1: BN}, {segmentation,...,instance_future}_head (conv1x1)
//     BevHeads      the chosen module under "fiery." or "tiny.", so a checkpoint of the other
//                   kind fails to load with every key named instead of loading by accident
//     HdMapHead     trunk.{0: conv3x3, 1: BN}, classifier (conv1x1)
//   Init          LibTorch's defaults (PyTorch's), except each residual block's last BN weight
//                 starts at 0 (FIERY builds its ResNet-18 with zero_init_residual=True).
//   Concurrency   forward() in eval mode is safe from several threads (no state changes).
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"

#include <cstdint>

#include "model/names/model_namespace.h"
#include "stages/heads/heads_options.pb.h"

namespace tbp::model {

// Output channels of each head.
inline constexpr int64_t kSegmentationChannels = 2;  // background, vehicle
inline constexpr int64_t kCenternessChannels = 1;
inline constexpr int64_t kOffsetChannels = 2;
inline constexpr int64_t kFlowChannels = 2;

// Raw head outputs, each [N, k, X, Y] (N = B' for a per-state module, or [B, T'+1, k, X, Y]
// from BevHeads).
struct BevHeadOutputs {
  torch::Tensor segmentation, centerness, offset, flow;
};

// Bilinear upsampling (align_corners = false) to skip's exact size, conv1x1 (no bias), BN,
// then + skip. For even sizes this is FIERY's x2 upsample.
class UpsamplingAddImpl : public torch::nn::Module {
 public:
  UpsamplingAddImpl(int64_t in_channels, int64_t out_channels);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& skip);

  torch::nn::Conv2d conv{nullptr};
  dist::SyncableBatchNorm2d bn{nullptr};
};
TORCH_MODULE(UpsamplingAdd);

// A head: conv3x3 in->in (no bias) + BN + ReLU + conv1x1 in->out (bias), as a Sequential
// (indices 0..3) so that its keys are FIERY's.
torch::nn::Sequential MakeConvHead(int64_t in_channels, int64_t out_channels);

class FieryDecoderImpl : public torch::nn::Module {
 public:
  explicit FieryDecoderImpl(int64_t in_channels = 64);
  // x [B', C_in, X, Y] -> raw outputs [B', k, X, Y].
  BevHeadOutputs forward(const torch::Tensor& x);

  torch::nn::Conv2d first_conv{nullptr};
  dist::SyncableBatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr};
  UpsamplingAdd up3_skip{nullptr}, up2_skip{nullptr}, up1_skip{nullptr};
  torch::nn::Sequential segmentation_head{nullptr}, instance_center_head{nullptr}, instance_offset_head{nullptr},
      instance_future_head{nullptr};

 private:
  int64_t in_channels_;
};
TORCH_MODULE(FieryDecoder);

class TinyHeadsImpl : public torch::nn::Module {
 public:
  TinyHeadsImpl(int64_t in_channels, int64_t hidden);
  // x [B', C_in, X, Y] -> raw outputs [B', k, X, Y].
  BevHeadOutputs forward(const torch::Tensor& x);

  torch::nn::Sequential shared{nullptr};
  torch::nn::Conv2d segmentation_head{nullptr}, instance_center_head{nullptr}, instance_offset_head{nullptr},
      instance_future_head{nullptr};

 private:
  int64_t in_channels_;
};
TORCH_MODULE(TinyHeads);

class BevHeadsImpl : public torch::nn::Module {
 public:
  // Throws c10::Error for non-positive channel counts.
  explicit BevHeadsImpl(const HeadsOptions& options);
  // states [B, T'+1, C_in, X, Y] -> each output [B, T'+1, k, X, Y]; states are decoded
  // independently (time folded into the batch).
  BevHeadOutputs forward(const torch::Tensor& states);
  // The per-state module: [B', C_in, X, Y] -> [B', k, X, Y].
  BevHeadOutputs ForwardStates(const torch::Tensor& x);

  HeadsOptions::Kind kind() const { return kind_; }
  int64_t in_channels() const { return in_channels_; }

  FieryDecoder fiery{nullptr};  // set when kind == FIERY
  TinyHeads tiny{nullptr};      // set when kind == TINY

 private:
  HeadsOptions::Kind kind_;
  int64_t in_channels_;
};
TORCH_MODULE(BevHeads);

struct HdMapOutputs {
  torch::Tensor map_feat;  // [B, C_map, X, Y] after ReLU
  torch::Tensor logits;    // [B, n_map, X, Y]
};

class HdMapHeadImpl : public torch::nn::Module {
 public:
  HdMapHeadImpl(int64_t in_channels, int64_t channels, int64_t classes);
  explicit HdMapHeadImpl(const MapHeadOptions& options)
      : HdMapHeadImpl(options.in_channels(), options.channels(), options.classes()) {}
  // bev [B, C_bev, X, Y] (the present frame) -> {map_feat, logits}.
  HdMapOutputs forward(const torch::Tensor& bev);

  int64_t in_channels() const { return in_channels_; }
  int64_t channels() const { return channels_; }
  int64_t classes() const { return classes_; }

  torch::nn::Sequential trunk{nullptr};   // 0: conv3x3 (no bias), 1: BN, 2: ReLU
  torch::nn::Conv2d classifier{nullptr};  // conv1x1 with bias

 private:
  int64_t in_channels_, channels_, classes_;
};
TORCH_MODULE(HdMapHead);

}  // namespace tbp::model
