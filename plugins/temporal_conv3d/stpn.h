// Stpn: MotionNet's spatio-temporal pyramid network (docs/model.md), adapted to a short
// past (T+1 = 3) and to any grid size. Pure LibTorch; the plugin wraps it (conv3d_net.h).
//
//   Input    forward(x [B, T+1, C_in, X, Y]), oldest -> present.
//   Output   [B, widths[0], X, Y]: one feature map for the present, the time axis reduced.
//   Layout   w = widths, S = w.size() - 1 stages, the first `temporal_stages` of them temporal.
//     frame     per frame (time folded into the batch): conv3x3 C_in->w0, conv3x3 w0->w0.
//     stage s   conv3x3 stride 2 w[s-1]->w[s], conv3x3 w[s]->w[s] (per frame while time is left);
//               a temporal stage then applies Conv3d kernel (3,1,1) w[s]->w[s] over time.
//     time      after the last temporal stage (after `frame` if there is none) the time axis is
//               max-pooled away; the remaining stages are 2-D only.
//     skips     skip[0] = max over time of `frame`'s output, skip[s] = max over time of stage
//               s's output (for 2-D stages there is no time left to pool); the deepest stage's
//               output is the bottleneck, not a skip.
//     decoder   for s = S-1 .. 0: nearest upsampling to skip[s]'s EXACT size, concat
//               [up, skip[s]], conv3x3 (w[s+1]+w[s])->w[s], conv3x3 w[s]->w[s].
//   Every conv is conv -> BatchNorm -> ReLU, without a conv bias (the BN's shift replaces it, and
//   a bias in front of a train-mode BN would get an exactly-zero gradient).
//   Time (the T+1 = 3 adaptation, decided): MotionNet's temporal convs have no time padding and
//            collapse 5 frames -> 3 -> 1; with 3 frames the second would have nothing left. By
//            default (valid_time_conv = false) every temporal conv pads time by 1 and keeps all
//            T+1 frames, and time is max-pooled once, after the last temporal stage. Pooling after
//            EACH temporal stage was rejected: the second temporal conv would then see one frame
//            whose outer taps multiply only padding, so those weights would never learn.
//            valid_time_conv = true is MotionNet's exact form (needs T+1 >= 2*temporal_stages+1).
//   Small grids (decided: clamp): a stride-2 conv halves an axis of size n to ceil(n/2), but
//            only while the result stays >= min_size (default 2); otherwise that stage keeps the
//            axis (stride 1 on it). So no divisibility is needed and a 5x5 grid goes 3, 2, 2, ..
//            and never reaches 1x1, where a train-mode BatchNorm with batch 1 has one value per
//            channel and fails. The strides are fixed at construction from (rows, cols); other
//            grid sizes still run (upsampling always targets the skip's exact size).
//   Names    frame.{0,1}.{conv,bn}, stages.<i>.{down,conv}.{conv,bn}, stages.<i>.temporal.{conv,bn}
//            (temporal stages only), decoder.<i>.{conv1,conv2}.{conv,bn} (i = 0 is the deepest).
//   Concurrency: forward() keeps no state; in eval mode it is safe from several threads.
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"
#include "model/layers/conv_bn_relu.h"

#include <array>
#include <cstdint>
#include <vector>

namespace tbp::plugins {

struct StpnOptions {
  int64_t in_channels = 0;                           // C_in (the BEV channels)
  std::vector<int64_t> widths = {32, 64, 128, 256};  // w0 (per frame) then one per stage
  int64_t temporal_stages = 2;                       // how many of the stages are temporal
  bool valid_time_conv = false;                      // MotionNet's unpadded temporal convs
  int64_t time_steps = 3;                            // T+1 (checked for valid_time_conv)
  int64_t rows = 0, cols = 0;                        // the grid the strides are chosen for
  int64_t min_size = 2;                              // smallest downsampled axis (clamp)
};

// Per-stage (rows, cols) after each stride-2 conv of the clamp rule above; entry s-1 is
// stage s's output size. Public for the tests and for callers that size things.
std::vector<std::array<int64_t, 2>> StpnStageSizes(int64_t rows, int64_t cols, int64_t stages, int64_t min_size);

// Max over the time axis of a channels-first 3-D tensor: [B, C, T, H, W] -> [B, C, H, W].
torch::Tensor MaxOverTime(const torch::Tensor& x);

// Conv3d kernel (3,1,1) over time (no bias) -> BatchNorm3d -> ReLU, on [B, C, T, H, W];
// time padding 1 keeps T, padding 0 gives T - 2.
class TemporalConvImpl : public torch::nn::Module {
 public:
  TemporalConvImpl(int64_t channels, int64_t time_padding);
  torch::Tensor forward(const torch::Tensor& x) { return torch::relu(bn(conv(x))); }
  torch::nn::Conv3d conv{nullptr};
  dist::SyncableBatchNorm3d bn{nullptr};
};
TORCH_MODULE(TemporalConv);

// One encoder stage: stride-2 conv, conv, and (temporal stages only) the temporal conv.
class StpnStageImpl : public torch::nn::Module {
 public:
  StpnStageImpl(int64_t in, int64_t out, std::array<int64_t, 2> stride, bool is_temporal, int64_t time_padding);
  layers::ConvBnRelu down{nullptr};
  layers::ConvBnRelu conv{nullptr};
  TemporalConv temporal{nullptr};  // null for a 2-D stage
};
TORCH_MODULE(StpnStage);

// One decoder level: two convs after the concat.
class StpnUpImpl : public torch::nn::Module {
 public:
  StpnUpImpl(int64_t in, int64_t out);
  torch::Tensor forward(const torch::Tensor& deeper, const torch::Tensor& skip);
  layers::ConvBnRelu conv1{nullptr};
  layers::ConvBnRelu conv2{nullptr};
};
TORCH_MODULE(StpnUp);

class StpnImpl : public torch::nn::Module {
 public:
  explicit StpnImpl(const StpnOptions& options);

  struct Encoded {
    std::vector<torch::Tensor> skips;  // skip[s]: [B, w[s], ...], s = 0 .. S-1
    torch::Tensor bottleneck;          // [B, w[S], ...]
  };
  Encoded encode(const torch::Tensor& x);
  torch::Tensor decode(const Encoded& encoded);
  torch::Tensor forward(const torch::Tensor& x) { return decode(encode(x)); }

  const StpnOptions& options() const { return options_; }

  torch::nn::ModuleList frame{nullptr};
  torch::nn::ModuleList stages{nullptr};
  torch::nn::ModuleList decoder{nullptr};

 private:
  StpnOptions options_;
};
TORCH_MODULE(Stpn);

}  // namespace tbp::plugins
