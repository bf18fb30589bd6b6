#include "model/backbone/resnet.h"

#include <array>

namespace tbp::model {
namespace {

namespace nn = torch::nn;

struct DepthSpec {
  bool bottleneck;
  std::array<int, 4> blocks;
};

DepthSpec SpecFor(int depth) {
  switch (depth) {
    case 18: return {false, {2, 2, 2, 2}};
    case 34: return {false, {3, 4, 6, 3}};
    case 50: return {true, {3, 4, 6, 3}};
    case 101: return {true, {3, 4, 23, 3}};
    default: break;
  }
  TORCH_CHECK(false, "ResNet depth must be 18, 34, 50 or 101, got ", depth);
}

nn::Conv2d Conv(int in, int out, int k, int stride, int pad) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
}

// torchvision's BatchNorm2d defaults: eps 1e-5, momentum 0.1, affine, tracking stats.
dist::SyncableBatchNorm2d Bn(int c) { return dist::SyncableBatchNorm2d(nn::BatchNorm2dOptions(c)); }

}  // namespace

int ResNetStageChannels(int depth, int stage_index) {
  TORCH_CHECK(stage_index >= 0 && stage_index < 4, "ResNet stage index must be 0..3, got ", stage_index);
  return (64 << stage_index) * (SpecFor(depth).bottleneck ? 4 : 1);
}

ResNetBlockImpl::ResNetBlockImpl(bool bottleneck, int in_channels, int planes, int stride, bool stride_in_1x1)
    : bottleneck_(bottleneck) {
  const int expansion = bottleneck ? 4 : 1;
  const int out_channels = planes * expansion;
  if (bottleneck) {
    const int s1 = stride_in_1x1 ? stride : 1;
    const int s3 = stride_in_1x1 ? 1 : stride;
    conv1 = register_module("conv1", Conv(in_channels, planes, 1, s1, 0));
    bn1 = register_module("bn1", Bn(planes));
    conv2 = register_module("conv2", Conv(planes, planes, 3, s3, 1));
    bn2 = register_module("bn2", Bn(planes));
    conv3 = register_module("conv3", Conv(planes, out_channels, 1, 1, 0));
    bn3 = register_module("bn3", Bn(out_channels));
  } else {
    conv1 = register_module("conv1", Conv(in_channels, planes, 3, stride, 1));
    bn1 = register_module("bn1", Bn(planes));
    conv2 = register_module("conv2", Conv(planes, planes, 3, 1, 1));
    bn2 = register_module("bn2", Bn(planes));
  }
  if (stride != 1 || in_channels != out_channels) {
    downsample =
        register_module("downsample", nn::Sequential(Conv(in_channels, out_channels, 1, stride, 0), Bn(out_channels)));
  }
}

torch::Tensor ResNetBlockImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = torch::relu(bn1(conv1(x)));
  if (bottleneck_) {
    y = torch::relu(bn2(conv2(y)));
    y = bn3(conv3(y));
  } else {
    y = bn2(conv2(y));
  }
  y = y + (downsample ? downsample->forward(x) : x);
  return torch::relu(y);
}

ResNetImpl::ResNetImpl(const ResNetOptions& options) : options_(options) {
  const DepthSpec spec = SpecFor(options.depth);
  TORCH_CHECK(!options.out_indices.empty(), "ResNet out_indices must not be empty");
  for (int i : options.out_indices) {
    TORCH_CHECK(i >= 0 && i < 4, "ResNet out_indices entries must be 0..3, got ", i);
  }
  TORCH_CHECK(options.frozen_stages >= -1 && options.frozen_stages <= 4, "ResNet frozen_stages must be -1..4, got ",
              options.frozen_stages);

  conv1 = register_module("conv1", Conv(3, 64, 7, 2, 3));
  bn1 = register_module("bn1", Bn(64));
  const int expansion = spec.bottleneck ? 4 : 1;
  int in_channels = 64;
  std::array<nn::Sequential*, 4> layers = {&layer1, &layer2, &layer3, &layer4};
  for (int s = 0; s < 4; ++s) {
    const int planes = 64 << s;
    nn::Sequential layer;
    for (int b = 0; b < spec.blocks[s]; ++b) {
      const int stride = (b == 0 && s > 0) ? 2 : 1;
      layer->push_back(ResNetBlock(spec.bottleneck, in_channels, planes, stride, options.stride_in_1x1));
      in_channels = planes * expansion;
    }
    *layers[s] = register_module("layer" + std::to_string(s + 1), layer);
  }
  ApplyFreezing();
}

std::vector<torch::Tensor> ResNetImpl::forward(const torch::Tensor& images) {
  // Stops after the deepest requested stage (out_indices {1} on an R101 skips nothing,
  // but {0,1} skips layer3/layer4).
  int last = 0;
  for (int i : options_.out_indices) last = std::max(last, i);
  TORCH_CHECK(images.dim() == 4 && images.size(1) == 3, "ResNet expects [N,3,H,W] images, got ", images.sizes());
  torch::Tensor x = torch::relu(bn1(conv1(images)));
  x = torch::max_pool2d(x, 3, 2, 1);
  std::array<torch::Tensor, 4> stages;
  std::array<nn::Sequential*, 4> layers = {&layer1, &layer2, &layer3, &layer4};
  for (int s = 0; s <= last; ++s) {
    x = (*layers[s])->forward(x);
    stages[s] = x;
  }
  std::vector<torch::Tensor> out;
  out.reserve(options_.out_indices.size());
  for (int i : options_.out_indices) out.push_back(stages[i]);
  return out;
}

std::vector<int64_t> ResNetImpl::out_channels() const {
  std::vector<int64_t> c;
  for (int i : options_.out_indices) c.push_back(ResNetStageChannels(options_.depth, i));
  return c;
}

void ResNetImpl::train(bool on) {
  torch::nn::Module::train(on);
  ApplyFreezing();
}

void ResNetImpl::ApplyFreezing() {
  auto freeze = [](torch::nn::Module& m) {
    m.eval();
    for (auto& p : m.parameters()) p.set_requires_grad(false);
  };
  if (options_.frozen_stages >= 0) {
    freeze(*conv1);
    freeze(*bn1);
  }
  std::array<nn::Sequential*, 4> layers = {&layer1, &layer2, &layer3, &layer4};
  for (int s = 1; s <= options_.frozen_stages; ++s) freeze(**layers[s - 1]);
  if (options_.norm_eval && is_training()) {
    for (auto& m : modules(/*include_self=*/false)) {
      if (auto* bn = m->as<dist::SyncableBatchNormImpl>()) bn->eval();
    }
  }
}

}  // namespace tbp::model
