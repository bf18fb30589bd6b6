// The spatial GRU, Bottleneck and FuturePrediction (plugins/temporal_gru/spatial_gru.h): the
// cell on hand-set 1-channel weights against the written-out formula (with FIERY's (1 - r)),
// the roll-out over T', the residual of a Bottleneck, and every GRU block starting at h0.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "plugins/temporal_gru/spatial_gru.h"

namespace tbp::plugins::gru {
namespace {

using torch::indexing::Slice;

const double kBnScale = 1.0 / std::sqrt(1.0 + 1e-5);  // eval BatchNorm, initial statistics

// A 3x3 kernel [1, 2, 3, 3] that only uses the centre tap: out = a * x + c * h.
torch::Tensor CentreTaps(double a, double c) {
  torch::Tensor w = torch::zeros({1, 2, 3, 3});
  w[0][0][1][1] = a;
  w[0][1][1][1] = c;
  return w;
}

TEST(SpatialGruTest, CellMatchesHandWorkedFormula) {
  SpatialGRU gru(1, 1);
  gru->eval();
  torch::NoGradGuard no_grad;
  const double au = 0.7, cu = -0.4, bu = 0.3;  // u = sigmoid(au x + cu h + bu)
  const double ar = -0.5, cr = 0.9, br = 1.2;  // r = sigmoid(ar x + cr h + br)
  const double wx = 0.8, wh = 1.5;             // h~ = relu(bn(wx x + wh (1 - r) h))
  gru->conv_update->weight.copy_(CentreTaps(au, cu));
  gru->conv_update->bias.fill_(bu);
  gru->conv_reset->weight.copy_(CentreTaps(ar, cr));
  gru->conv_reset->bias.fill_(br);
  gru->conv_state_tilde->conv->weight.copy_(CentreTaps(wx, wh));

  torch::manual_seed(11);
  const torch::Tensor x = torch::randn({2, 1, 4, 5});
  const torch::Tensor h = torch::randn({2, 1, 4, 5});
  const torch::Tensor out = gru->Cell(x, h);
  ASSERT_EQ(out.sizes(), h.sizes());
  const auto sig = [](double v) { return 1.0 / (1.0 + std::exp(-v)); };
  int checked = 0;
  for (int64_t b = 0; b < 2; ++b) {
    for (int64_t i = 0; i < 4; ++i) {
      for (int64_t j = 0; j < 5; ++j) {
        const double xv = x[b][0][i][j].item<double>(), hv = h[b][0][i][j].item<double>();
        const double u = sig(au * xv + cu * hv + bu), r = sig(ar * xv + cr * hv + br);
        const double tilde = std::max(0.0, (wx * xv + wh * (1.0 - r) * hv) * kBnScale);
        const double expect = (1.0 - u) * hv + u * tilde;
        const double with_r = (1.0 - u) * hv + u * std::max(0.0, (wx * xv + wh * r * hv) * kBnScale);
        EXPECT_NEAR(out[b][0][i][j].item<double>(), expect, 1e-5) << b << " " << i << " " << j;
        if (std::abs(expect - with_r) > 1e-3) ++checked;  // cells where r vs (1 - r) would show
      }
    }
  }
  EXPECT_GT(checked, 10);
}

TEST(SpatialGruTest, RollsEachStepFromThePreviousOutput) {
  torch::manual_seed(12);
  SpatialGRU gru(3, 4);
  gru->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({2, 3, 3, 5, 6});  // [B, T', C_in, X, Y]
  const torch::Tensor h0 = torch::randn({2, 4, 5, 6});
  const torch::Tensor out = gru(x, h0);
  ASSERT_EQ(out.sizes(), (std::vector<int64_t>{2, 3, 4, 5, 6}));
  torch::Tensor h = h0;
  for (int64_t t = 0; t < 3; ++t) {
    h = gru->Cell(x.select(1, t), h);
    EXPECT_TRUE(torch::allclose(out.select(1, t), h, 1e-6, 1e-6)) << "t = " << t;
  }
  EXPECT_FALSE(torch::allclose(out.select(1, 0), out.select(1, 1), 1e-3, 1e-3));
}

TEST(BottleneckTest, ZeroUpProjectionIsIdentityAndShapeIsKept) {
  torch::manual_seed(13);
  Bottleneck block(6);
  block->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({2, 6, 5, 7});
  const torch::Tensor y = block(x);
  EXPECT_EQ(y.sizes(), x.sizes());
  EXPECT_FALSE(torch::allclose(y, x, 1e-4, 1e-4));
  block->conv_up_project->weight.zero_();  // residual branch = relu(bn(0)) = 0
  EXPECT_TRUE(torch::allclose(block(x), x, 1e-6, 1e-6));
  EXPECT_EQ(block->conv_down_project->weight.sizes(), (std::vector<int64_t>{3, 6, 1, 1}));
}

TEST(FuturePredictionTest, EveryGruBlockStartsFromH0) {
  torch::manual_seed(14);
  FuturePrediction future(/*latent=*/2, /*channels=*/4, /*gru_blocks=*/2, /*res_layers=*/0);
  future->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({1, 3, 2, 5, 4});
  const torch::Tensor h0 = torch::randn({1, 4, 5, 4});
  SpatialGRUImpl& first = future->spatial_grus->at<SpatialGRUImpl>(0);
  SpatialGRUImpl& second = future->spatial_grus->at<SpatialGRUImpl>(1);
  const torch::Tensor expect = second.forward(first.forward(x, h0), h0);
  EXPECT_TRUE(torch::allclose(future(x, h0), expect, 1e-6, 1e-6));
}

TEST(FuturePredictionTest, BottlenecksRunOnEveryStep) {
  torch::manual_seed(15);
  FuturePrediction future(2, 4, 1, 2);
  future->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::randn({2, 3, 2, 5, 4});
  const torch::Tensor h0 = torch::randn({2, 4, 5, 4});
  torch::Tensor expect = future->spatial_grus->at<SpatialGRUImpl>(0).forward(x, h0);
  auto& res = future->res_blocks->at<torch::nn::SequentialImpl>(0);
  ASSERT_EQ(res.size(), 2u);
  for (int64_t t = 0; t < 3; ++t) {
    torch::Tensor step = expect.select(1, t);
    step = res.at<BottleneckImpl>(1).forward(res.at<BottleneckImpl>(0).forward(step));
    EXPECT_TRUE(torch::allclose(future(x, h0).select(1, t), step, 1e-5, 1e-5)) << "t = " << t;
  }
}

}  // namespace
}  // namespace tbp::plugins::gru
