// The `tiny` backbone (docs/model.md): level sizes, names, and that each level is the
// neck's 1x1 conv of the stage it names.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/backbone/tiny_backbone.h"

namespace tbp::model {
namespace {

TEST(TinyBackbone, TwoLevelsAtStrides8And16) {
  TinyBackbone net(32);
  net->eval();
  const auto levels = net->forward(torch::randn({6, 3, 64, 128}));
  ASSERT_EQ(levels.size(), 2u);
  EXPECT_EQ(levels[0].sizes(), torch::IntArrayRef({6, 32, 8, 16}));
  EXPECT_EQ(levels[1].sizes(), torch::IntArrayRef({6, 32, 4, 8}));  // 160 tokens per camera in all
}

TEST(TinyBackbone, LevelsAreTheNeckOfStage2AndStage3) {
  torch::manual_seed(0);
  TinyBackbone net(8);
  net->eval();
  const torch::Tensor x = torch::randn({2, 3, 32, 48});
  const torch::Tensor a = net->stage2(net->stage1(net->stem->forward(x)));
  const torch::Tensor b = net->stage3(a);
  const auto& neck0 = net->neck[0]->as<torch::nn::Conv2d>();
  // The 1x1 conv by hand: a channel mix plus bias at every pixel.
  const torch::Tensor by_hand =
      torch::einsum("oc,nchw->nohw", {neck0->weight.squeeze(-1).squeeze(-1), a}) + neck0->bias.view({1, -1, 1, 1});
  const auto levels = net->forward(x);
  EXPECT_TRUE(torch::allclose(levels[0], by_hand, 1e-5, 1e-5));
  EXPECT_EQ(levels[1].sizes(), torch::IntArrayRef({2, 8, b.size(2), b.size(3)}));
}

TEST(TinyBackbone, StateDictNames) {
  TinyBackbone net(32);
  const auto params = net->named_parameters();
  for (const char* name : {"stem.0.weight", "stem.1.weight", "stage1.conv1.weight", "stage1.downsample.0.weight",
                           "stage3.bn2.bias", "neck.0.weight", "neck.1.bias"}) {
    EXPECT_TRUE(params.contains(name)) << name;
  }
  EXPECT_TRUE(net->named_buffers().contains("stem.1.running_mean"));
}

TEST(TinyBackbone, RejectsNonImages) {
  TinyBackbone net(8);
  EXPECT_THROW(net->forward(torch::randn({1, 4, 32, 32})), c10::Error);
}

}  // namespace
}  // namespace tbp::model
