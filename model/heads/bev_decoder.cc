#include "model/heads/bev_decoder.h"

#include "model/backbone/resnet.h"

namespace tbp::model {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

nn::Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride, bool bias) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(k / 2).bias(bias));
}

// torchvision's BasicBlock through the backbone's block (same names: conv1 bn1 conv2 bn2
// downsample), with FIERY's zero_init_residual: each block starts as its shortcut.
ResNetBlock BasicBlock(int64_t in, int64_t planes, int64_t stride) {
  ResNetBlock block(/*bottleneck=*/false, static_cast<int>(in), static_cast<int>(planes), static_cast<int>(stride),
                    /*stride_in_1x1=*/false);
  torch::NoGradGuard no_grad;
  block->bn2->weight.zero_();
  return block;
}

nn::Sequential ResLayer(int64_t in, int64_t planes, int64_t stride) {
  return nn::Sequential(BasicBlock(in, planes, stride), BasicBlock(planes, planes, 1));
}

void CheckStates(const torch::Tensor& x, int64_t channels, const char* module) {
  TORCH_CHECK(x.dim() == 4 && x.size(1) == channels, module, " expects [N, ", channels, ", X, Y], got ", x.sizes());
}

}  // namespace

UpsamplingAddImpl::UpsamplingAddImpl(int64_t in_channels, int64_t out_channels) {
  conv = register_module("conv", Conv(in_channels, out_channels, 1, 1, /*bias=*/false));
  bn = register_module("bn", dist::SyncableBatchNorm2d(out_channels));
}

torch::Tensor UpsamplingAddImpl::forward(const torch::Tensor& x, const torch::Tensor& skip) {
  // To the skip's size rather than x2: a stride-2 stage rounds odd sizes up (13 -> 7 -> 4),
  // so x2 would overshoot (8 vs 7). For even sizes both give the same sampling grid.
  torch::Tensor up = F::interpolate(x, F::InterpolateFuncOptions()
                                           .size(std::vector<int64_t>{skip.size(2), skip.size(3)})
                                           .mode(torch::kBilinear)
                                           .align_corners(false));
  return bn(conv(up)) + skip;
}

nn::Sequential MakeConvHead(int64_t in_channels, int64_t out_channels) {
  return nn::Sequential(Conv(in_channels, in_channels, 3, 1, /*bias=*/false), dist::SyncableBatchNorm2d(in_channels),
                        nn::ReLU(), Conv(in_channels, out_channels, 1, 1, /*bias=*/true));
}

FieryDecoderImpl::FieryDecoderImpl(int64_t in_channels) : in_channels_(in_channels) {
  TORCH_CHECK(in_channels > 0, "FieryDecoder in_channels must be positive, got ", in_channels);
  first_conv = register_module("first_conv", Conv(in_channels, 64, 7, 2, /*bias=*/false));
  bn1 = register_module("bn1", dist::SyncableBatchNorm2d(64));
  layer1 = register_module("layer1", ResLayer(64, 64, 1));
  layer2 = register_module("layer2", ResLayer(64, 128, 2));
  layer3 = register_module("layer3", ResLayer(128, 256, 2));
  up3_skip = register_module("up3_skip", UpsamplingAdd(256, 128));
  up2_skip = register_module("up2_skip", UpsamplingAdd(128, 64));
  up1_skip = register_module("up1_skip", UpsamplingAdd(64, in_channels));
  segmentation_head = register_module("segmentation_head", MakeConvHead(in_channels, kSegmentationChannels));
  instance_center_head = register_module("instance_center_head", MakeConvHead(in_channels, kCenternessChannels));
  instance_offset_head = register_module("instance_offset_head", MakeConvHead(in_channels, kOffsetChannels));
  instance_future_head = register_module("instance_future_head", MakeConvHead(in_channels, kFlowChannels));
}

BevHeadOutputs FieryDecoderImpl::forward(const torch::Tensor& x) {
  CheckStates(x, in_channels_, "FieryDecoder");
  torch::Tensor y = torch::relu(bn1(first_conv(x)));   // X/2
  const torch::Tensor skip2 = layer1->forward(y);      // 64, X/2
  const torch::Tensor skip3 = layer2->forward(skip2);  // 128, X/4
  y = layer3->forward(skip3);                          // 256, X/8
  y = up3_skip(y, skip3);
  y = up2_skip(y, skip2);
  y = up1_skip(y, x);
  return {segmentation_head->forward(y), instance_center_head->forward(y), instance_offset_head->forward(y),
          instance_future_head->forward(y)};
}

TinyHeadsImpl::TinyHeadsImpl(int64_t in_channels, int64_t hidden) : in_channels_(in_channels) {
  TORCH_CHECK(in_channels > 0 && hidden > 0, "TinyHeads channels must be positive, got in_channels ", in_channels,
              ", hidden ", hidden);
  shared = register_module("shared", nn::Sequential(Conv(in_channels, hidden, 3, 1, /*bias=*/false),
                                                    dist::SyncableBatchNorm2d(hidden), nn::ReLU()));
  segmentation_head = register_module("segmentation_head", Conv(hidden, kSegmentationChannels, 1, 1, true));
  instance_center_head = register_module("instance_center_head", Conv(hidden, kCenternessChannels, 1, 1, true));
  instance_offset_head = register_module("instance_offset_head", Conv(hidden, kOffsetChannels, 1, 1, true));
  instance_future_head = register_module("instance_future_head", Conv(hidden, kFlowChannels, 1, 1, true));
}

BevHeadOutputs TinyHeadsImpl::forward(const torch::Tensor& x) {
  CheckStates(x, in_channels_, "TinyHeads");
  const torch::Tensor y = shared->forward(x);
  return {segmentation_head(y), instance_center_head(y), instance_offset_head(y), instance_future_head(y)};
}

BevHeadsImpl::BevHeadsImpl(const HeadsOptions& options) : kind_(options.kind()), in_channels_(options.in_channels()) {
  switch (kind_) {
    case HeadsOptions::FIERY: fiery = register_module("fiery", FieryDecoder(in_channels_)); break;
    case HeadsOptions::TINY: tiny = register_module("tiny", TinyHeads(in_channels_, options.hidden())); break;
  }
  TORCH_CHECK(fiery || tiny, "BevHeads: unknown HeadsOptions.kind ", static_cast<int>(kind_));
}

BevHeadOutputs BevHeadsImpl::ForwardStates(const torch::Tensor& x) {
  return fiery ? fiery->forward(x) : tiny->forward(x);
}

BevHeadOutputs BevHeadsImpl::forward(const torch::Tensor& states) {
  TORCH_CHECK(states.dim() == 5 && states.size(2) == in_channels_, "BevHeads expects [B, T'+1, ", in_channels_,
              ", X, Y], got ", states.sizes());
  const int64_t b = states.size(0), t = states.size(1);
  BevHeadOutputs out = ForwardStates(states.flatten(0, 1));
  for (torch::Tensor* o : {&out.segmentation, &out.centerness, &out.offset, &out.flow}) {
    std::vector<int64_t> shape = {b, t};
    for (int64_t d = 1; d < o->dim(); ++d) shape.push_back(o->size(d));
    *o = o->reshape(shape);
  }
  return out;
}

HdMapHeadImpl::HdMapHeadImpl(int64_t in_channels, int64_t channels, int64_t classes)
    : in_channels_(in_channels), channels_(channels), classes_(classes) {
  TORCH_CHECK(in_channels > 0 && channels > 0 && classes > 0, "HdMapHead sizes must be positive, got in_channels ",
              in_channels, ", channels ", channels, ", classes ", classes);
  trunk = register_module("trunk", nn::Sequential(Conv(in_channels, channels, 3, 1, /*bias=*/false),
                                                  dist::SyncableBatchNorm2d(channels), nn::ReLU()));
  classifier = register_module("classifier", Conv(channels, classes, 1, 1, /*bias=*/true));
}

HdMapOutputs HdMapHeadImpl::forward(const torch::Tensor& bev) {
  CheckStates(bev, in_channels_, "HdMapHead");
  torch::Tensor feat = trunk->forward(bev);
  torch::Tensor logits = classifier(feat);
  return {std::move(feat), std::move(logits)};
}

}  // namespace tbp::model
