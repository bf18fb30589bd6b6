#include "plugins/temporal_conv3d/stpn.h"

#include <string>

namespace tbp::plugins {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

namespace {

// [B*T, C, H, W] (time folded into the batch, frame-major per sample) <-> [B, C, T, H, W].
torch::Tensor FoldedTo3d(const torch::Tensor& x, int64_t batch) {
  return x.view({batch, x.size(0) / batch, x.size(1), x.size(2), x.size(3)}).permute({0, 2, 1, 3, 4});
}
torch::Tensor ThreeDToFolded(const torch::Tensor& x) { return x.permute({0, 2, 1, 3, 4}).flatten(0, 1); }

}  // namespace

std::vector<std::array<int64_t, 2>> StpnStageSizes(int64_t rows, int64_t cols, int64_t stages, int64_t min_size) {
  std::vector<std::array<int64_t, 2>> sizes;
  std::array<int64_t, 2> size = {rows, cols};
  for (int64_t s = 0; s < stages; ++s) {
    for (int64_t& n : size) {
      const int64_t halved = (n + 1) / 2;  // a 3x3 stride-2 conv with padding 1
      if (halved >= min_size) n = halved;
    }
    sizes.push_back(size);
  }
  return sizes;
}

torch::Tensor MaxOverTime(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 5, "MaxOverTime expects [B, C, T, H, W], got ", x.sizes());
  return std::get<0>(x.max(2));
}

TemporalConvImpl::TemporalConvImpl(int64_t channels, int64_t time_padding) {
  conv = register_module(
      "conv", nn::Conv3d(nn::Conv3dOptions(channels, channels, {3, 1, 1}).padding({time_padding, 0, 0}).bias(false)));
  bn = register_module("bn", dist::SyncableBatchNorm3d(channels));
}

StpnStageImpl::StpnStageImpl(int64_t in, int64_t out, std::array<int64_t, 2> stride, bool is_temporal,
                             int64_t time_padding) {
  down = register_module("down", layers::ConvBnRelu(in, out, 3, stride));
  conv = register_module("conv", layers::ConvBnRelu(out, out, 3));
  if (is_temporal) temporal = register_module("temporal", TemporalConv(out, time_padding));
}

StpnUpImpl::StpnUpImpl(int64_t in, int64_t out) {
  conv1 = register_module("conv1", layers::ConvBnRelu(in, out, 3));
  conv2 = register_module("conv2", layers::ConvBnRelu(out, out, 3));
}

torch::Tensor StpnUpImpl::forward(const torch::Tensor& deeper, const torch::Tensor& skip) {
  // To the skip's exact size: equal to x2 where the stage halved, a copy where it clamped.
  const torch::Tensor up = F::interpolate(
      deeper, F::InterpolateFuncOptions().size(std::vector<int64_t>{skip.size(2), skip.size(3)}).mode(torch::kNearest));
  return conv2(conv1(torch::cat({up, skip}, 1)));
}

StpnImpl::StpnImpl(const StpnOptions& options) : options_(options) {
  const auto& w = options.widths;
  const int64_t num_stages = static_cast<int64_t>(w.size()) - 1;
  TORCH_CHECK(options.in_channels > 0, "Stpn: in_channels must be positive, got ", options.in_channels);
  TORCH_CHECK(num_stages >= 1, "Stpn: widths needs at least 2 entries (per-frame width + one stage), got ", w.size());
  for (int64_t c : w) TORCH_CHECK(c > 0, "Stpn: every width must be positive, got ", c);
  TORCH_CHECK(options.temporal_stages >= 0 && options.temporal_stages <= num_stages,
              "Stpn: temporal_stages must be in [0, ", num_stages, "] (the number of stages), got ",
              options.temporal_stages);
  TORCH_CHECK(options.time_steps >= 1, "Stpn: time_steps must be positive, got ", options.time_steps);
  TORCH_CHECK(!options.valid_time_conv || options.time_steps >= 2 * options.temporal_stages + 1,
              "Stpn: valid_time_conv with ", options.temporal_stages,
              " temporal stages needs T+1 >= ", 2 * options.temporal_stages + 1, " frames, got ", options.time_steps);
  TORCH_CHECK(options.rows > 0 && options.cols > 0, "Stpn: rows and cols must be positive, got ", options.rows, "x",
              options.cols);
  TORCH_CHECK(options.min_size >= 1, "Stpn: min_size must be >= 1, got ", options.min_size);

  frame = register_module("frame", nn::ModuleList());
  frame->push_back(layers::ConvBnRelu(options.in_channels, w[0], 3));
  frame->push_back(layers::ConvBnRelu(w[0], w[0], 3));

  stages = register_module("stages", nn::ModuleList());
  const auto sizes = StpnStageSizes(options.rows, options.cols, num_stages, options.min_size);
  std::array<int64_t, 2> previous = {options.rows, options.cols};
  const int64_t time_padding = options.valid_time_conv ? 0 : 1;
  for (int64_t s = 1; s <= num_stages; ++s) {
    const auto& size = sizes[s - 1];
    const std::array<int64_t, 2> stride = {size[0] == previous[0] ? 1 : 2, size[1] == previous[1] ? 1 : 2};
    stages->push_back(StpnStage(w[s - 1], w[s], stride, s <= options.temporal_stages, time_padding));
    previous = size;
  }

  decoder = register_module("decoder", nn::ModuleList());
  for (int64_t s = num_stages - 1; s >= 0; --s) decoder->push_back(StpnUp(w[s + 1] + w[s], w[s]));
}

StpnImpl::Encoded StpnImpl::encode(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 5 && x.size(2) == options_.in_channels, "Stpn: input must be [B, T+1, ", options_.in_channels,
              ", X, Y], got ", x.sizes());
  const int64_t batch = x.size(0);
  const int64_t num_stages = static_cast<int64_t>(stages->size());
  Encoded out;

  // While time is left, h is [B*t, C, H, W] (frames folded into the batch); afterwards [B, C, H, W].
  torch::Tensor h = x.flatten(0, 1);
  for (size_t i = 0; i < frame->size(); ++i) h = frame->at<layers::ConvBnReluImpl>(i).forward(h);
  out.skips.push_back(MaxOverTime(FoldedTo3d(h, batch)));
  if (options_.temporal_stages == 0) h = out.skips.back();

  for (int64_t s = 1; s <= num_stages; ++s) {
    auto& stage = stages->at<StpnStageImpl>(s - 1);
    h = stage.conv(stage.down(h));
    torch::Tensor level = h;  // what the decoder sees from this stage
    if (!stage.temporal.is_empty()) {
      const torch::Tensor h3 = stage.temporal(FoldedTo3d(h, batch));  // [B, C, t', H, W]
      level = MaxOverTime(h3);
      // The last temporal stage ends time; an earlier one hands its frames on.
      h = s == options_.temporal_stages ? level : ThreeDToFolded(h3);
    }
    if (s < num_stages) {
      out.skips.push_back(level);
    } else {
      out.bottleneck = level;
    }
  }
  return out;
}

torch::Tensor StpnImpl::decode(const Encoded& encoded) {
  const int64_t num_stages = static_cast<int64_t>(stages->size());
  TORCH_CHECK(static_cast<int64_t>(encoded.skips.size()) == num_stages, "Stpn: decode expects ", num_stages,
              " skips, got ", encoded.skips.size());
  torch::Tensor h = encoded.bottleneck;
  for (int64_t i = 0; i < num_stages; ++i) {
    h = decoder->at<StpnUpImpl>(i).forward(h, encoded.skips[num_stages - 1 - i]);
  }
  return h;
}

}  // namespace tbp::plugins
