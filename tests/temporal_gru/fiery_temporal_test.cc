// FIERY's temporal block (plugins/temporal_gru/fiery_temporal.h) against naive computations:
// the causal conv as a sum of per-frame 2-D convs, the pyramid statistic as a loop, and
// causality of a whole block (outputs at time k ignore inputs after k).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <array>
#include <cmath>
#include <set>
#include <string>

#include "plugins/temporal_gru/fiery_temporal.h"

namespace tbp::plugins::gru {
namespace {

namespace F = torch::nn::functional;

// BatchNorm in eval mode with its initial statistics (mean 0, var 1, weight 1, bias 0).
const double kBnScale = 1.0 / std::sqrt(1.0 + 1e-5);

TEST(CausalConv3dTest, MatchesPerFrameConv2dWithLeftPaddedTime) {
  torch::manual_seed(1);
  CausalConv3d conv(2, 3, std::array<int64_t, 3>{2, 3, 3});
  conv->eval();
  const torch::Tensor x = torch::randn({2, 2, 4, 5, 6});
  torch::NoGradGuard no_grad;
  const torch::Tensor y = conv(x);
  ASSERT_EQ(y.sizes(), (std::vector<int64_t>{2, 3, 4, 5, 6}));
  const torch::Tensor w = conv->conv->weight;  // [3, 2, 2, 3, 3]: time tap 0 sees t-1, tap 1 sees t
  for (int64_t t = 0; t < 4; ++t) {
    torch::Tensor expect = F::conv2d(x.select(2, t), w.select(2, 1), F::Conv2dFuncOptions().padding(1));
    if (t > 0) expect = expect + F::conv2d(x.select(2, t - 1), w.select(2, 0), F::Conv2dFuncOptions().padding(1));
    expect = torch::relu(expect * kBnScale);
    EXPECT_TRUE(torch::allclose(y.select(2, t), expect, 1e-5, 1e-5)) << "t = " << t;
  }
}

TEST(CausalSpatioTemporalMeanTest, MatchesLoopOverWindow) {
  torch::manual_seed(2);
  const torch::Tensor x = torch::randn({2, 3, 4, 5, 7});
  const torch::Tensor m = CausalSpatioTemporalMean(x);
  ASSERT_EQ(m.sizes(), (std::vector<int64_t>{2, 3, 4, 1, 1}));
  for (int64_t b = 0; b < 2; ++b) {
    for (int64_t c = 0; c < 3; ++c) {
      for (int64_t t = 0; t < 4; ++t) {
        double sum = 0;
        int count = 0;
        for (int64_t s = std::max<int64_t>(0, t - 1); s <= t; ++s) {
          for (int64_t i = 0; i < 5; ++i) {
            for (int64_t j = 0; j < 7; ++j, ++count) sum += x[b][c][s][i][j].item<double>();
          }
        }
        EXPECT_NEAR(m[b][c][t][0][0].item<double>(), sum / count, 1e-5) << b << " " << c << " " << t;
      }
    }
  }
}

TEST(TemporalBlockTest, OutputAtTimeKIgnoresLaterInputs) {
  torch::manual_seed(3);
  TemporalBlock block(6, 6, /*pyramid_pooling=*/true);
  block->eval();  // train-mode BatchNorm statistics would mix times
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({2, 6, 4, 7, 5});
  const torch::Tensor y = block(x);
  ASSERT_EQ(y.sizes(), x.sizes());
  for (int64_t k = 0; k + 1 < 4; ++k) {
    torch::Tensor changed = x.clone();
    changed.slice(2, k + 1) += torch::randn_like(changed.slice(2, k + 1)) * 3.0;
    const torch::Tensor y2 = block(changed);
    EXPECT_TRUE(torch::allclose(y.slice(2, 0, k + 1), y2.slice(2, 0, k + 1), 1e-6, 1e-6)) << "k = " << k;
    EXPECT_FALSE(torch::allclose(y.select(2, k + 1), y2.select(2, k + 1), 1e-3, 1e-3)) << "k = " << k;
  }
}

TEST(TemporalBlockTest, PyramidBranchAddsAGlobalTerm) {
  // The 3x3 paths only see a cell's neighbours, so a change in corner (0, 0) of frame 0
  // cannot reach the far corner (8, 8) of output time 1 without the pyramid branch; with it,
  // the change moves the spatial mean of the window {0, 1} and so every cell of time 1.
  torch::manual_seed(4);
  TemporalBlock with(18, 18, true), without(18, 18, false);
  with->eval();
  without->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({1, 18, 2, 9, 9});
  torch::Tensor changed = x.clone();
  changed.index_put_({0, torch::indexing::Slice(), 0, 0, 0}, 40.0);
  const auto far = [](const torch::Tensor& y) { return y.index({0, torch::indexing::Slice(), 1, 8, 8}); };
  EXPECT_TRUE(torch::allclose(far(without(x)), far(without(changed)), 1e-6, 1e-6));
  EXPECT_FALSE(torch::allclose(far(with(x)), far(with(changed)), 1e-6, 1e-6));
}

TEST(TemporalBlockTest, ProjectsResidualWhenWidthChanges) {
  torch::manual_seed(5);
  TemporalBlock block(6, 8, true);
  std::set<std::string> names;
  for (const auto& p : block->named_parameters()) names.insert(p.key());
  EXPECT_TRUE(names.count("projection.0.weight"));
  EXPECT_TRUE(names.count("paths.0.1.conv.weight"));
  EXPECT_TRUE(names.count("paths.2.0.conv.weight"));
  EXPECT_TRUE(names.count("pyramid.conv.conv.weight"));
  // 3 paths of 6/2 = 3 channels + max(1, 3/3) = 1 pyramid channel feed the aggregation.
  EXPECT_EQ(block->aggregation->conv->weight.size(1), 10);
  block->eval();
  EXPECT_EQ(block(torch::randn({1, 6, 3, 5, 4})).sizes(), (std::vector<int64_t>{1, 8, 3, 5, 4}));
  TemporalBlock same(6, 6, true);
  EXPECT_TRUE(same->projection.is_empty());
}

TEST(FieryTemporalTest, PresentDependsOnOldestFrameAndIsTheLastTime) {
  torch::manual_seed(6);
  FieryTemporal temporal(5, 6, /*num_blocks=*/2, true);
  temporal->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor bev = torch::randn({2, 3, 5, 13, 10});  // [B, T+1, C_bev, X, Y]
  const torch::Tensor s0 = temporal(bev);
  ASSERT_EQ(s0.sizes(), (std::vector<int64_t>{2, 6, 13, 10}));
  const torch::Tensor all = temporal->ForwardAllTimes(bev);
  ASSERT_EQ(all.sizes(), (std::vector<int64_t>{2, 6, 3, 13, 10}));
  EXPECT_TRUE(torch::equal(s0, all.select(2, 2)));
  // Two (2,3,3) causal blocks see 3 frames: the oldest one reaches the present.
  torch::Tensor changed = bev.clone();
  changed.select(1, 0) += 2.0;
  EXPECT_FALSE(torch::allclose(temporal(changed), s0, 1e-4, 1e-4));
}

TEST(FieryTemporalTest, NoBlocksIsTheReducedPresentFrame) {
  torch::manual_seed(7);
  FieryTemporal temporal(5, 4, /*num_blocks=*/0, true);
  temporal->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor bev = torch::randn({1, 2, 5, 4, 3});
  const torch::Tensor expect =
      F::conv2d(bev.select(1, 1), temporal->reduce->weight, F::Conv2dFuncOptions().bias(temporal->reduce->bias));
  EXPECT_TRUE(torch::allclose(temporal(bev), expect, 1e-5, 1e-5));
}

}  // namespace
}  // namespace tbp::plugins::gru
