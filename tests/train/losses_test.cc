// The protocol's losses (docs/evaluation.md) on hand-built tensors: TC16's expected values,
// hand-worked centre and HD-map cases, the uncertainty weighting written out by hand, and the
// top-k against a naive sort.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "train/losses.h"

namespace tbp::train {
namespace {

TEST(LossesTest, Tc16aTopKSegmentation) {
  // 2 frames of 4 pixels (2x2), logits 0, targets [0, 0, 1, 1]; k = int(0.25 * 4) = 1.
  const torch::Tensor logits = torch::zeros({1, 2, 2, 2, 2});
  const torch::Tensor target = torch::tensor({0, 0, 1, 1, 0, 0, 1, 1}, torch::kLong).view({1, 2, 2, 2});
  const double loss = TopKSegmentationLoss(logits, target, {1.0, 2.0}, 0.25, 0.95).item<double>();
  EXPECT_NEAR(loss, (2 * std::log(2.0) + 0.95 * 2 * std::log(2.0)) / 2, 1e-6);
  EXPECT_NEAR(loss, 1.351637, 1e-6);
}

TEST(LossesTest, Tc16bMaskedL1) {
  // S = 2, C = 2, 2 pixels (1x2), pred 0. t0: px0 = (1, 2), px1 ignored; t1: px0 ignored, px1 = (-1, 1).
  torch::Tensor target = torch::full({1, 2, 2, 1, 2}, 255.0f);
  target[0][0][0][0][0] = 1;
  target[0][0][1][0][0] = 2;
  target[0][1][0][0][1] = -1;
  target[0][1][1][0][1] = 1;
  const torch::Tensor pred = torch::zeros({1, 2, 2, 1, 2}, torch::requires_grad());
  const torch::Tensor loss = MaskedL1Loss(pred, target, 0.95);
  EXPECT_NEAR(loss.item<double>(), 2.45, 1e-6);
  loss.backward();
  // Ignored pixels get no gradient; t1 px1 gets 0.95 / 2 per channel, with the sign of -(target).
  EXPECT_EQ(pred.grad()[0][0][0][0][1].item<float>(), 0.0f);
  EXPECT_NEAR(pred.grad()[0][1][0][0][1].item<float>(), 0.95 / 2, 1e-6);
  EXPECT_NEAR(pred.grad()[0][1][1][0][1].item<float>(), -0.95 / 2, 1e-6);
}

TEST(LossesTest, L1WithNoValidPixelIsZeroWithFiniteGradient) {
  const torch::Tensor pred = torch::ones({1, 1, 2, 2, 2}, torch::requires_grad());
  const torch::Tensor loss = MaskedL1Loss(pred, torch::full({1, 1, 2, 2, 2}, 255.0f), 0.95);
  EXPECT_EQ(loss.item<double>(), 0.0);
  loss.backward();
  EXPECT_TRUE(torch::isfinite(pred.grad()).all().item<bool>());
  EXPECT_EQ(pred.grad().abs().sum().item<float>(), 0.0f);
}

// Two ranks with half the batch each, dividing by the global valid count / 2 (what the
// trainer's normaliser returns): the average of their losses and of their gradients is the
// whole batch's, although the halves have very different numbers of valid pixels.
TEST(LossesTest, L1NormalisedByTheGlobalCountAveragesToTheWholeBatch) {
  torch::manual_seed(4);
  const torch::Tensor pred = torch::randn({2, 3, 2, 4, 4}, torch::requires_grad());
  torch::Tensor target = torch::randn({2, 3, 2, 4, 4});
  target.select(0, 0).select(1, 0).slice(1, 0, 3).fill_(255.0f);  // sample 0 loses most pixels
  const torch::Tensor whole = MaskedL1Loss(pred, target, 0.95);
  const torch::Tensor whole_grad = torch::autograd::grad({whole}, {pred})[0];
  const int64_t global = target.select(2, 0).ne(255.0f).sum().item<int64_t>();
  torch::Tensor mean_loss = torch::zeros({});
  torch::Tensor mean_grad = torch::zeros_like(pred);
  for (int64_t r = 0; r < 2; ++r) {
    const torch::Tensor mine = pred.slice(0, r, r + 1);
    const torch::Tensor loss =
        MaskedL1Loss(mine, target.slice(0, r, r + 1), 0.95, [&](int64_t) { return global / 2.0; });
    mean_loss = mean_loss + loss.detach() / 2;
    mean_grad = mean_grad + torch::autograd::grad({loss}, {pred})[0] / 2;
  }
  EXPECT_NEAR(mean_loss.item<double>(), whole.item<double>(), 1e-6);
  EXPECT_TRUE(torch::allclose(mean_grad, whole_grad, 1e-6, 1e-7));
  // Each rank's own count would weight the half with few valid pixels up: not the batch.
  const auto local = [&](int64_t r) { return MaskedL1Loss(pred.slice(0, r, r + 1), target.slice(0, r, r + 1), 0.95); };
  EXPECT_GT(std::abs(((local(0) + local(1)) / 2).item<double>() - whole.item<double>()), 1e-3);
}

TEST(LossesTest, CentreIsDiscountedMeanSquaredError) {
  // 2 frames x 2 pixels: t0 errors 1, 0; t1 errors 0.5, 0 -> (1 + 0.95 * 0.25) / 4.
  const torch::Tensor pred = torch::zeros({1, 2, 1, 1, 2});
  const torch::Tensor target = torch::tensor({1.0f, 0.0f, 0.5f, 0.0f}).view({1, 2, 1, 1, 2});
  EXPECT_NEAR(CentreLoss(pred, target, 0.95).item<double>(), (1 + 0.95 * 0.25) / 4, 1e-7);
}

TEST(LossesTest, HdMapIsBinaryCrossEntropyWithLogits) {
  const torch::Tensor logits = torch::tensor({0.0f, 2.0f, -1.0f, 0.5f}).view({1, 2, 1, 2});
  const torch::Tensor target = torch::tensor({1, 0, 0, 1}, torch::kByte).view({1, 2, 1, 2});
  auto bce = [](double z, double y) {
    return -(y * std::log(1 / (1 + std::exp(-z))) + (1 - y) * std::log(1 - 1 / (1 + std::exp(-z))));
  };
  const double expected = (bce(0, 1) + bce(2, 0) + bce(-1, 0) + bce(0.5, 1)) / 4;
  EXPECT_NEAR(HdMapLoss(logits, target).item<double>(), expected, 1e-6);
}

TEST(LossesTest, TopKMatchesNaiveSortPerSampleAndFrame) {
  torch::manual_seed(3);
  const int64_t b = 2, s = 3, c = 2, x = 5, y = 4;
  const torch::Tensor logits = torch::randn({b, s, c, x, y}, torch::kDouble).to(torch::kFloat);
  const torch::Tensor target = torch::randint(0, c, {b, s, x, y}, torch::kLong);
  const std::vector<double> w = {1.0, 2.0};
  const double ratio = 0.3;  // k = int(0.3 * 20) = 6
  const int64_t k = 6;
  double sum = 0;
  for (int64_t i = 0; i < b; ++i) {
    for (int64_t t = 0; t < s; ++t) {
      std::vector<double> losses;
      for (int64_t p = 0; p < x; ++p) {
        for (int64_t q = 0; q < y; ++q) {
          const double z0 = logits[i][t][0][p][q].item<float>(), z1 = logits[i][t][1][p][q].item<float>();
          const int64_t cls = target[i][t][p][q].item<int64_t>();
          const double lse = std::log(std::exp(z0) + std::exp(z1));
          losses.push_back(w[cls] * (lse - (cls == 0 ? z0 : z1)) * std::pow(0.95, t));
        }
      }
      std::sort(losses.rbegin(), losses.rend());
      for (int64_t j = 0; j < k; ++j) sum += losses[j];
    }
  }
  EXPECT_NEAR(TopKSegmentationLoss(logits, target, w, ratio, 0.95).item<double>(), sum / (b * s * k), 1e-5);
}

TEST(LossesTest, UncertaintyWeightingByHand) {
  LossWeighting weighting(true, 0.7);
  {
    torch::NoGradGuard no_grad;
    weighting->s_segmentation.fill_(0.5);
    weighting->s_centerness.fill_(1.0);
    weighting->s_offset.fill_(-1.0);
    weighting->s_flow.fill_(2.0);  // the regularisers then do not cancel (+0.5 - 0.5 + 1)
  }
  LossTerms t{torch::tensor(2.0), torch::tensor(3.0), torch::tensor(4.0), torch::tensor(5.0), torch::tensor(6.0)};
  const double expected = std::exp(-0.5) * 2 + 0.25 + 0.5 * std::exp(-1.0) * 3 + 0.5 + 0.5 * std::exp(1.0) * 4 - 0.5 +
                          0.5 * std::exp(-2.0) * 5 + 1.0 + 0.7 * 6;
  EXPECT_NEAR(weighting->forward(t).item<double>(), expected, 1e-5);
  EXPECT_EQ(weighting->parameters().size(), 4u);
  // Starting at s = 0 the weights are 1 and 1/2, as the protocol says.
  LossWeighting fresh(true, 1.0);
  EXPECT_NEAR(fresh->forward(t).item<double>(), 2 + 0.5 * (3 + 4 + 5) + 6, 1e-6);
  LossWeighting plain(false, 1.0);
  EXPECT_NEAR(plain->forward(t).item<double>(), 2 + 3 + 4 + 5 + 6, 1e-6);
  EXPECT_TRUE(plain->parameters().empty());
}

TEST(LossesTest, ShapeErrorsNameTheLoss) {
  try {
    TopKSegmentationLoss(torch::zeros({1, 2, 2, 3, 3}), torch::zeros({1, 2, 3, 4}, torch::kLong), {1.0, 2.0}, 0.25,
                         0.95);
    FAIL() << "no error";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("segmentation loss: target must be [B, S, X, Y]"), std::string::npos)
        << e.what();
  }
  try {
    MaskedL1Loss(torch::zeros({1, 2, 2, 3, 3}), torch::zeros({1, 2, 2, 3, 4}), 0.95);
    FAIL() << "no error";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("L1 loss"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tbp::train
