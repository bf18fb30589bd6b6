// The STPN building blocks against hand-worked values and naive per-frame recomputations:
// the temporal conv (kernel (3,1,1) set to a time average), the time max-pool, the
// small-grid stride clamp, and the skips the encoder hands to the decoder.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include "plugins/temporal_conv3d/stpn.h"

namespace tbp::plugins {
namespace {

const double kBnScale = 1.0 / std::sqrt(1.0 + 1e-5);  // eval BN with fresh stats: x / sqrt(1 + eps)

// Sets a (3,1,1) temporal conv to "average the three taps, per channel" (weight 1/3 on the
// diagonal in/out channel, 0 across channels).
void SetTimeAverage(TemporalConvImpl& t) {
  torch::NoGradGuard no_grad;
  auto w = t.conv->weight;  // [C, C, 3, 1, 1]
  w.zero_();
  for (int64_t c = 0; c < w.size(0); ++c) w[c][c].fill_(1.0 / 3.0);
}

TEST(Conv3dTemporalConv, PaddedAverageOverTimeHandWorked) {
  TemporalConv t(/*channels=*/2, /*time_padding=*/1);
  SetTimeAverage(*t);
  t->eval();
  // x [B=1, C=2, T=3, H=1, W=2]; time series per (channel, cell):
  //   c0 cell0: 3, 6, -3   -> means with zero padding (0+3+6)/3=3, (3+6-3)/3=2, (6-3+0)/3=1
  //   c0 cell1: 0, 0, 9    -> 0, 3, 3
  //   c1 cell0: -6, 0, 3   -> -2, -1, 1  -> ReLU 0, 0, 1
  //   c1 cell1: 1, 2, 3    -> 1, 2, 5/3
  torch::Tensor x = torch::tensor({3., 0., 6., 0., -3., 9.,  // c0: (t, cell) row-major
                                   -6., 1., 0., 2., 3., 3.})
                        .view({1, 2, 3, 1, 2});
  torch::Tensor expected = torch::tensor({3., 0., 2., 3., 1., 3.,  //
                                          0., 1., 0., 2., 1., 5. / 3.})
                               .view({1, 2, 3, 1, 2}) *
                           kBnScale;
  torch::Tensor y = t(x);
  ASSERT_EQ(y.sizes(), x.sizes());
  EXPECT_TRUE(torch::allclose(y, expected, 1e-5, 1e-6)) << y << "\nexpected\n" << expected;
}

TEST(Conv3dTemporalConv, ValidConvCollapsesThreeFramesToOne) {
  TemporalConv t(/*channels=*/1, /*time_padding=*/0);
  SetTimeAverage(*t);
  t->eval();
  // 3, 6, -3 -> one step (3+6-3)/3 = 2; -9, 0, 3 -> -2 -> ReLU 0.
  torch::Tensor x = torch::tensor({3., -9., 6., 0., -3., 3.}).view({1, 1, 3, 1, 2});
  torch::Tensor y = t(x);
  ASSERT_EQ(y.sizes(), (std::vector<int64_t>{1, 1, 1, 1, 2}));
  EXPECT_NEAR(y[0][0][0][0][0].item<double>(), 2.0 * kBnScale, 1e-6);
  EXPECT_NEAR(y[0][0][0][0][1].item<double>(), 0.0, 1e-6);
}

TEST(Conv3dMaxOverTime, HandWorked) {
  // [B=1, C=2, T=3, 1, 2]: c0 cell0 {1, 5, 2} -> 5, cell1 {-1, -4, -2} -> -1;
  //                        c1 cell0 {0, 0, 7} -> 7, cell1 {3, 8, 8} -> 8.
  torch::Tensor x = torch::tensor({1., -1., 5., -4., 2., -2., 0., 3., 0., 8., 7., 8.}).view({1, 2, 3, 1, 2});
  torch::Tensor expected = torch::tensor({5., -1., 7., 8.}).view({1, 2, 1, 2});
  EXPECT_TRUE(torch::equal(MaxOverTime(x), expected)) << MaxOverTime(x);
}

TEST(Conv3dStageSizes, HalvesWithCeilAndClampsAtMinSize) {
  using Sizes = std::vector<std::array<int64_t, 2>>;
  EXPECT_EQ(StpnStageSizes(50, 50, 4, 2), (Sizes{{25, 25}, {13, 13}, {7, 7}, {4, 4}}));
  EXPECT_EQ(StpnStageSizes(200, 200, 4, 2), (Sizes{{100, 100}, {50, 50}, {25, 25}, {13, 13}}));
  EXPECT_EQ(StpnStageSizes(13, 10, 4, 2), (Sizes{{7, 5}, {4, 3}, {2, 2}, {2, 2}}));
  EXPECT_EQ(StpnStageSizes(5, 5, 4, 2), (Sizes{{3, 3}, {2, 2}, {2, 2}, {2, 2}}));
  EXPECT_EQ(StpnStageSizes(1, 7, 3, 2), (Sizes{{1, 4}, {1, 2}, {1, 2}}));
  EXPECT_EQ(StpnStageSizes(5, 5, 3, 1), (Sizes{{3, 3}, {2, 2}, {1, 1}}));
}

StpnOptions SmallOptions(int64_t rows, int64_t cols) {
  StpnOptions o;
  o.in_channels = 3;
  o.widths = {4, 6, 8, 10};
  o.temporal_stages = 2;
  o.time_steps = 3;
  o.rows = rows;
  o.cols = cols;
  return o;
}

TEST(Conv3dStpn, EncoderSizesFollowTheClampRule) {
  torch::manual_seed(0);
  Stpn stpn(SmallOptions(13, 10));
  stpn->eval();
  const auto enc = stpn->encode(torch::randn({2, 3, 3, 13, 10}));
  ASSERT_EQ(enc.skips.size(), 3u);
  EXPECT_EQ(enc.skips[0].sizes(), (std::vector<int64_t>{2, 4, 13, 10}));
  EXPECT_EQ(enc.skips[1].sizes(), (std::vector<int64_t>{2, 6, 7, 5}));
  EXPECT_EQ(enc.skips[2].sizes(), (std::vector<int64_t>{2, 8, 4, 3}));
  EXPECT_EQ(enc.bottleneck.sizes(), (std::vector<int64_t>{2, 10, 2, 2}));
}

// The skips against a per-frame recomputation: each frame through the 2-D convs alone, the
// temporal conv on the stacked frames, and an elementwise max over a loop of frames.
TEST(Conv3dStpn, SkipsAreTheTimeMaxOfEachStage) {
  torch::manual_seed(1);
  Stpn stpn(SmallOptions(9, 8));
  stpn->eval();
  const int64_t batch = 2, frames = 3;
  torch::Tensor x = torch::randn({batch, frames, 3, 9, 8});
  torch::NoGradGuard no_grad;
  const auto enc = stpn->encode(x);

  std::vector<torch::Tensor> f0(frames);
  for (int64_t t = 0; t < frames; ++t) {
    f0[t] = stpn->frame->at<layers::ConvBnReluImpl>(1).forward(
        stpn->frame->at<layers::ConvBnReluImpl>(0).forward(x.select(1, t)));
  }
  torch::Tensor max0 = f0[0];
  for (int64_t t = 1; t < frames; ++t) max0 = torch::max(max0, f0[t]);
  EXPECT_TRUE(torch::allclose(enc.skips[0], max0, 1e-5, 1e-6));

  auto& stage1 = stpn->stages->at<StpnStageImpl>(0);
  std::vector<torch::Tensor> f1(frames);
  for (int64_t t = 0; t < frames; ++t) f1[t] = stage1.conv(stage1.down(f0[t]));
  const torch::Tensor t1 = stage1.temporal(torch::stack(f1, /*dim=*/2));  // [B, C, T, H, W]
  ASSERT_EQ(t1.size(2), frames);                                          // time padding keeps T
  torch::Tensor max1 = t1.select(2, 0);
  for (int64_t t = 1; t < frames; ++t) max1 = torch::max(max1, t1.select(2, t));
  EXPECT_TRUE(torch::allclose(enc.skips[1], max1, 1e-5, 1e-6));

  // The last temporal stage: time is pooled after it and the 2-D stage takes the pooled map.
  auto& stage2 = stpn->stages->at<StpnStageImpl>(1);
  std::vector<torch::Tensor> f2(frames);
  for (int64_t t = 0; t < frames; ++t) f2[t] = stage2.conv(stage2.down(t1.select(2, t)));
  const torch::Tensor t2 = stage2.temporal(torch::stack(f2, 2));
  torch::Tensor max2 = t2.select(2, 0);
  for (int64_t t = 1; t < frames; ++t) max2 = torch::max(max2, t2.select(2, t));
  EXPECT_TRUE(torch::allclose(enc.skips[2], max2, 1e-5, 1e-6));

  auto& stage3 = stpn->stages->at<StpnStageImpl>(2);
  EXPECT_TRUE(stage3.temporal.is_empty());
  EXPECT_TRUE(torch::allclose(enc.bottleneck, stage3.conv(stage3.down(max2)), 1e-5, 1e-6));
}

TEST(Conv3dStpn, ValidTimeConvIsMotionNetsCollapse) {
  StpnOptions o = SmallOptions(6, 6);
  o.valid_time_conv = true;
  o.time_steps = 5;  // 5 -> 3 -> 1, as in MotionNet
  torch::manual_seed(2);
  Stpn stpn(o);
  stpn->eval();
  torch::NoGradGuard no_grad;
  torch::Tensor x = torch::randn({1, 5, 3, 6, 6});
  const auto enc = stpn->encode(x);
  EXPECT_EQ(stpn->forward(x).sizes(), (std::vector<int64_t>{1, 4, 6, 6}));
  // Stage 1's temporal conv leaves 3 frames; recompute and check the skip is their max.
  std::vector<torch::Tensor> f1;
  auto& stage1 = stpn->stages->at<StpnStageImpl>(0);
  for (int64_t t = 0; t < 5; ++t) {
    const auto f0 = stpn->frame->at<layers::ConvBnReluImpl>(1).forward(
        stpn->frame->at<layers::ConvBnReluImpl>(0).forward(x.select(1, t)));
    f1.push_back(stage1.conv(stage1.down(f0)));
  }
  const torch::Tensor t1 = stage1.temporal(torch::stack(f1, 2));
  ASSERT_EQ(t1.size(2), 3);
  EXPECT_TRUE(torch::allclose(enc.skips[1], std::get<0>(t1.max(2)), 1e-5, 1e-6));

  o.time_steps = 3;  // two unpadded temporal convs need 5 frames
  EXPECT_THROW(Stpn{o}, c10::Error);
}

TEST(Conv3dStpn, ParameterNamesAndCount) {
  // widths {4, 8}, C_in 3, one temporal stage. Convs (no bias) + BN (weight, bias):
  //   frame.0 3*4*9 + 8 = 116   frame.1 4*4*9 + 8 = 152
  //   stages.0.down 4*8*9 + 16 = 304   .conv 8*8*9 + 16 = 592   .temporal 8*8*3 + 16 = 208
  //   decoder.0.conv1 (8+4)*4*9 + 8 = 440   .conv2 4*4*9 + 8 = 152          total 1964
  StpnOptions o;
  o.in_channels = 3;
  o.widths = {4, 8};
  o.temporal_stages = 1;
  o.rows = o.cols = 4;
  Stpn stpn(o);
  int64_t count = 0;
  for (const auto& p : stpn->parameters()) count += p.numel();
  EXPECT_EQ(count, 1964);
  const auto named = stpn->named_parameters();
  for (const char* key :
       {"frame.0.conv.weight", "frame.1.bn.bias", "stages.0.down.conv.weight", "stages.0.temporal.conv.weight",
        "stages.0.temporal.bn.weight", "decoder.0.conv1.conv.weight", "decoder.0.conv2.bn.bias"}) {
    EXPECT_NE(named.find(key), nullptr) << key;
  }
  EXPECT_EQ(named["stages.0.temporal.conv.weight"].sizes(), (std::vector<int64_t>{8, 8, 3, 1, 1}));
}

}  // namespace
}  // namespace tbp::plugins
