// The HD-map head: a hand-worked case with set weights, loop convolutions with random ones,
// names and shapes.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <cmath>

#include "model/heads/bev_decoder.h"
#include "tests/heads/naive_ops.h"

namespace tbp::model {
namespace {

TEST(HdMapHeadTest, HandSetWeightsGiveTheHandComputedMap) {
  torch::NoGradGuard no_grad;
  HdMapHead head(2, 2, 2);
  head->eval();  // BN: running mean 0, var 1, weight 1, bias 0
  auto conv = head->trunk[0]->as<torch::nn::Conv2d>();
  conv->weight.zero_();
  // map_feat 0 = relu(x0 - x1) (both at the centre tap);
  // map_feat 1 = relu(x1 one row up and one column left), zero beyond the border.
  conv->weight[0][0][1][1] = 1.0;
  conv->weight[0][1][1][1] = -1.0;
  conv->weight[1][1][0][0] = 1.0;
  head->classifier->weight.copy_(torch::tensor({1.0f, 2.0f, -1.0f, 0.5f}).reshape({2, 2, 1, 1}));
  head->classifier->bias.copy_(torch::tensor({0.25f, -0.5f}));

  const float x0[3][2] = {{1, 2}, {3, -4}, {0, 5}};
  const float x1[3][2] = {{2, 1}, {-1, 6}, {7, 2}};
  torch::Tensor bev = torch::zeros({1, 2, 3, 2});
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 2; ++j) {
      bev[0][0][i][j] = x0[i][j];
      bev[0][1][i][j] = x1[i][j];
    }
  }
  const HdMapOutputs out = head->forward(bev);
  ASSERT_EQ(out.map_feat.sizes().vec(), (std::vector<int64_t>{1, 2, 3, 2}));
  ASSERT_EQ(out.logits.sizes().vec(), (std::vector<int64_t>{1, 2, 3, 2}));
  const float s = static_cast<float>(1.0 / std::sqrt(1.0 + 1e-5));  // BN eval scale
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 2; ++j) {
      const float f0 = std::max(0.0f, (x0[i][j] - x1[i][j]) * s);
      const float f1 = std::max(0.0f, (i > 0 && j > 0 ? x1[i - 1][j - 1] : 0.0f) * s);
      EXPECT_NEAR(out.map_feat[0][0][i][j].item<float>(), f0, 1e-5) << i << "," << j;
      EXPECT_NEAR(out.map_feat[0][1][i][j].item<float>(), f1, 1e-5) << i << "," << j;
      EXPECT_NEAR(out.logits[0][0][i][j].item<float>(), 1.0f * f0 + 2.0f * f1 + 0.25f, 1e-5);
      EXPECT_NEAR(out.logits[0][1][i][j].item<float>(), -1.0f * f0 + 0.5f * f1 - 0.5f, 1e-5);
    }
  }
  // Two cells worked fully by hand: (1,1): f0 = relu(-4-6) = 0, f1 = x1[0][0] = 2 -> logits
  // 4.25 and 0.5; (0,0): f0 = relu(1-2) = 0, f1 = 0 (border) -> logits 0.25 and -0.5.
  EXPECT_NEAR(out.logits[0][0][1][1].item<float>(), 2 * 2 * s + 0.25f, 1e-5);
  EXPECT_NEAR(out.logits[0][1][1][1].item<float>(), 0.5f * 2 * s - 0.5f, 1e-5);
  EXPECT_NEAR(out.logits[0][0][0][0].item<float>(), 0.25f, 1e-6);
  EXPECT_NEAR(out.logits[0][1][0][0].item<float>(), -0.5f, 1e-6);
}

TEST(HdMapHeadTest, RandomWeightsEqualLoopConvolutions) {
  torch::NoGradGuard no_grad;
  HdMapHead head(3, 4, 2);
  testing::Randomize(*head, 3);
  head->eval();
  const torch::Tensor bev = torch::randn({2, 3, 5, 6});
  const HdMapOutputs out = head->forward(bev);
  auto conv = head->trunk[0]->as<torch::nn::Conv2d>();
  auto bn = head->trunk[1]->as<tbp::dist::SyncableBatchNorm2d>();
  for (int64_t b = 0; b < 2; ++b) {
    const torch::Tensor feat = torch::relu(testing::NaiveBnEval(testing::NaiveConv(bev[b], conv->weight), *bn));
    const torch::Tensor logits = testing::NaiveConv(feat, head->classifier->weight, head->classifier->bias);
    EXPECT_TRUE(torch::allclose(out.map_feat[b], feat, 1e-4, 1e-5)) << b;
    EXPECT_TRUE(torch::allclose(out.logits[b], logits, 1e-4, 1e-5)) << b;
  }
}

TEST(HdMapHeadTest, OptionsDefaultsAndNames) {
  HdMapHead head{MapHeadOptions()};  // paper: 256 -> 64 -> 2
  std::map<std::string, std::vector<int64_t>> shapes;
  for (const auto& p : head->named_parameters()) shapes[p.key()] = p.value().sizes().vec();
  EXPECT_EQ(shapes.size(), 5u);  // trunk.0.weight, trunk.1.{weight,bias}, classifier.{weight,bias}
  EXPECT_EQ(shapes["trunk.0.weight"], (std::vector<int64_t>{64, 256, 3, 3}));
  EXPECT_EQ(shapes["trunk.1.weight"], (std::vector<int64_t>{64}));
  EXPECT_EQ(shapes["classifier.weight"], (std::vector<int64_t>{2, 64, 1, 1}));
  EXPECT_EQ(shapes["classifier.bias"], (std::vector<int64_t>{2}));
  EXPECT_THROW(head->forward(torch::randn({1, 32, 4, 4})), c10::Error);
}

}  // namespace
}  // namespace tbp::model
