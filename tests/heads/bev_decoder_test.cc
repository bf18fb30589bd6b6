// The BEV decoder and heads: shapes at even and odd grids, parameter count and names,
// the upsample-to-skip rule against a loop bilinear, TinyHeads against loop convolutions,
// and time folding against per-state runs.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <map>
#include <string>

#include "model/heads/bev_decoder.h"
#include "tests/heads/naive_ops.h"

namespace tbp::model {
namespace {

using testing::NaiveBilinear;
using testing::NaiveBnEval;
using testing::NaiveConv;
using testing::Randomize;

void ExpectShapes(const BevHeadOutputs& out, std::vector<int64_t> lead, int64_t rows, int64_t cols) {
  auto shape = [&](int64_t k) {
    std::vector<int64_t> s = lead;
    s.insert(s.end(), {k, rows, cols});
    return s;
  };
  EXPECT_EQ(out.segmentation.sizes().vec(), shape(2));
  EXPECT_EQ(out.centerness.sizes().vec(), shape(1));
  EXPECT_EQ(out.offset.sizes().vec(), shape(2));
  EXPECT_EQ(out.flow.sizes().vec(), shape(2));
}

int64_t CountParameters(const torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

// Hand count: conv in*out*k*k (+out with bias), BN 2*c (weight, bias; statistics are buffers).
int64_t ConvP(int64_t in, int64_t out, int64_t k, bool bias = false) { return in * out * k * k + (bias ? out : 0); }
int64_t BnP(int64_t c) { return 2 * c; }
int64_t BlockP(int64_t in, int64_t out) {
  return ConvP(in, out, 3) + BnP(out) + ConvP(out, out, 3) + BnP(out) + (in != out ? ConvP(in, out, 1) + BnP(out) : 0);
}
int64_t HeadP(int64_t c, int64_t k) { return ConvP(c, c, 3) + BnP(c) + ConvP(c, k, 1, true); }

TEST(FieryDecoderTest, ShapesOnEvenAndOddGrids) {
  torch::NoGradGuard no_grad;
  FieryDecoder decoder(64);
  decoder->eval();
  ExpectShapes(decoder->forward(torch::randn({2, 64, 16, 16})), {2}, 16, 16);
  // 13 -> 7 -> 4 -> 2 on the way down; the upsamples must land on 4, 7 and 13 again.
  ExpectShapes(decoder->forward(torch::randn({1, 64, 13, 10})), {1}, 13, 10);
  ExpectShapes(decoder->forward(torch::randn({1, 64, 1, 1})), {1}, 1, 1);
}

TEST(FieryDecoderTest, OtherInputWidthsDecodeAtTheirOwnWidth) {
  torch::NoGradGuard no_grad;
  FieryDecoder decoder(32);
  decoder->eval();
  ExpectShapes(decoder->forward(torch::randn({1, 32, 9, 12})), {1}, 9, 12);
  EXPECT_EQ(decoder->up1_skip->conv->weight.sizes().vec(), (std::vector<int64_t>{32, 64, 1, 1}));
  EXPECT_EQ(decoder->segmentation_head[0]->as<torch::nn::Conv2d>()->weight.size(0), 32);
  EXPECT_THROW(decoder->forward(torch::randn({1, 64, 8, 8})), c10::Error);
}

TEST(FieryDecoderTest, ParameterCountIsFieryS) {
  FieryDecoder decoder(64);
  const int64_t c = 64;
  const int64_t expected = ConvP(c, 64, 7) + BnP(64)              // first_conv, bn1
                           + 2 * BlockP(64, 64)                   // layer1
                           + BlockP(64, 128) + BlockP(128, 128)   // layer2 (downsample in block 0)
                           + BlockP(128, 256) + BlockP(256, 256)  // layer3
                           + ConvP(256, 128, 1) + BnP(128) + ConvP(128, 64, 1) + BnP(64) + ConvP(64, c, 1) + BnP(c) +
                           HeadP(c, 2) + HeadP(c, 1) + HeadP(c, 2) + HeadP(c, 2);
  EXPECT_EQ(expected, 3168071);
  EXPECT_EQ(CountParameters(*decoder), expected);
  // docs/model.md quotes "~2.9 M" for FIERY's decoder.
  EXPECT_NEAR(static_cast<double>(CountParameters(*decoder)), 2.9e6, 0.1 * 2.9e6);
}

TEST(FieryDecoderTest, StateDictNamesAreStable) {
  FieryDecoder decoder(64);
  std::map<std::string, std::vector<int64_t>> shapes;
  for (const auto& p : decoder->named_parameters()) shapes[p.key()] = p.value().sizes().vec();
  for (const auto& b : decoder->named_buffers()) shapes[b.key()] = b.value().sizes().vec();
  const std::map<std::string, std::vector<int64_t>> expected = {
      {"first_conv.weight", {64, 64, 7, 7}},
      {"bn1.weight", {64}},
      {"bn1.running_mean", {64}},
      {"layer1.1.conv2.weight", {64, 64, 3, 3}},
      {"layer2.0.conv1.weight", {128, 64, 3, 3}},
      {"layer2.0.downsample.0.weight", {128, 64, 1, 1}},
      {"layer2.0.downsample.1.running_var", {128}},
      {"layer3.1.bn2.bias", {256}},
      {"up3_skip.conv.weight", {128, 256, 1, 1}},
      {"up2_skip.bn.weight", {64}},
      {"up1_skip.conv.weight", {64, 64, 1, 1}},
      {"segmentation_head.0.weight", {64, 64, 3, 3}},
      {"segmentation_head.1.weight", {64}},
      {"segmentation_head.3.weight", {2, 64, 1, 1}},
      {"segmentation_head.3.bias", {2}},
      {"instance_center_head.3.weight", {1, 64, 1, 1}},
      {"instance_offset_head.3.bias", {2}},
      {"instance_future_head.3.weight", {2, 64, 1, 1}},
  };
  for (const auto& [name, shape] : expected) {
    ASSERT_TRUE(shapes.count(name)) << "missing " << name;
    EXPECT_EQ(shapes[name], shape) << name;
  }
  EXPECT_FALSE(shapes.count("segmentation_head.0.bias")) << "the head's conv3x3 has no bias";
  EXPECT_FALSE(shapes.count("layer1.0.downsample.0.weight")) << "layer1 keeps 64 channels at stride 1";
  EXPECT_FALSE(shapes.count("layer4.0.conv1.weight"));
}

TEST(FieryDecoderTest, ResidualBlocksStartAsTheirShortcut) {
  FieryDecoder decoder(64);
  for (const auto& p : decoder->named_parameters()) {
    if (p.key().find(".bn2.weight") != std::string::npos) {
      EXPECT_EQ(p.value().abs().max().item<float>(), 0.0f) << p.key() << " (zero_init_residual)";
    }
  }
}

TEST(UpsamplingAddTest, ResizesToTheSkipSizeBilinearlyThenAdds) {
  torch::NoGradGuard no_grad;
  UpsamplingAdd up(1, 1);
  up->eval();
  up->conv->weight.fill_(2.0);
  const double bn_scale = 1.0 / std::sqrt(1.0 + up->bn->options.eps());  // running stats 0 / 1
  const torch::Tensor x = torch::arange(6, torch::kFloat).reshape({1, 1, 2, 3});
  for (auto [rows, cols] : {std::pair<int64_t, int64_t>{4, 6}, {3, 5}, {4, 5}}) {
    const torch::Tensor skip = torch::randn({1, 1, rows, cols});
    const torch::Tensor expected = NaiveBilinear(x[0], rows, cols) * 2.0 * bn_scale + skip[0];
    const torch::Tensor got = up(x, skip);
    ASSERT_EQ(got.sizes().vec(), (std::vector<int64_t>{1, 1, rows, cols}));
    EXPECT_TRUE(torch::allclose(got[0], expected, 1e-5, 1e-5)) << rows << "x" << cols << "\n" << got << expected;
  }
  // A hand-worked value: 2x3 -> 4x6, output (0, 1) samples source (0, 0.25): 0.75*0 + 0.25*1.
  EXPECT_NEAR(NaiveBilinear(x[0], 4, 6)[0][0][1].item<float>(), 0.25f, 1e-6);
}

TEST(TinyHeadsTest, ShapesAtFiftyAndAtAnOddGrid) {
  torch::NoGradGuard no_grad;
  TinyHeads heads(32, 32);
  heads->eval();
  ExpectShapes(heads->forward(torch::randn({5, 32, 50, 50})), {5}, 50, 50);
  ExpectShapes(heads->forward(torch::randn({2, 32, 13, 13})), {2}, 13, 13);
  EXPECT_EQ(CountParameters(*heads), ConvP(32, 32, 3) + BnP(32) + ConvP(32, 2, 1, true) + ConvP(32, 1, 1, true) +
                                         ConvP(32, 2, 1, true) + ConvP(32, 2, 1, true));
}

TEST(TinyHeadsTest, EqualsLoopConvolutions) {
  torch::NoGradGuard no_grad;
  TinyHeads heads(3, 4);
  Randomize(*heads, 11);
  heads->eval();
  const torch::Tensor x = torch::randn({1, 3, 5, 4});
  const BevHeadOutputs out = heads->forward(x);
  auto conv0 = heads->shared[0]->as<torch::nn::Conv2d>();
  auto bn = heads->shared[1]->as<tbp::dist::SyncableBatchNorm2d>();
  const torch::Tensor hidden = torch::relu(NaiveBnEval(NaiveConv(x[0], conv0->weight), *bn));
  auto head = [&](const torch::nn::Conv2d& c) { return NaiveConv(hidden, c->weight, c->bias); };
  EXPECT_TRUE(torch::allclose(out.segmentation[0], head(heads->segmentation_head), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(out.centerness[0], head(heads->instance_center_head), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(out.offset[0], head(heads->instance_offset_head), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(out.flow[0], head(heads->instance_future_head), 1e-4, 1e-5));
}

HeadsOptions Options(HeadsOptions::Kind kind, int in_channels, int hidden = 64) {
  HeadsOptions o;
  o.set_kind(kind);
  o.set_in_channels(in_channels);
  o.set_hidden(hidden);
  return o;
}

TEST(BevHeadsTest, KindPicksTheModuleAndPrefixesItsNames) {
  BevHeads fiery(Options(HeadsOptions::FIERY, 64));
  BevHeads tiny(Options(HeadsOptions::TINY, 32, 16));
  std::map<std::string, torch::Tensor> f, t;
  for (const auto& p : fiery->named_parameters()) f[p.key()] = p.value();
  for (const auto& p : tiny->named_parameters()) t[p.key()] = p.value();
  EXPECT_TRUE(f.count("fiery.segmentation_head.1.weight"));
  EXPECT_TRUE(f.count("fiery.layer3.0.downsample.0.weight"));
  EXPECT_EQ(CountParameters(*fiery), 3168071);
  ASSERT_TRUE(t.count("tiny.shared.0.weight"));
  EXPECT_EQ(t["tiny.shared.0.weight"].sizes().vec(), (std::vector<int64_t>{16, 32, 3, 3}));
  EXPECT_EQ(t["tiny.instance_future_head.weight"].sizes().vec(), (std::vector<int64_t>{2, 16, 1, 1}));
  for (const auto& [name, _] : t) EXPECT_EQ(name.rfind("tiny.", 0), 0u) << name;
}

// Folding time into the batch must be a pure reshape: every (b, t) state decoded alone gives
// the same outputs (eval mode, so BN uses its running statistics, not batch statistics).
void ExpectTimeFoldingIsPerState(HeadsOptions::Kind kind, int channels, int64_t rows, int64_t cols) {
  torch::NoGradGuard no_grad;
  BevHeads heads(Options(kind, channels, 8));
  Randomize(*heads, 5);
  heads->eval();
  const int64_t b = 2, t = 3;
  const torch::Tensor states = torch::randn({b, t, channels, rows, cols});
  const BevHeadOutputs all = heads->forward(states);
  ExpectShapes(all, {b, t}, rows, cols);
  for (int64_t i = 0; i < b; ++i) {
    for (int64_t j = 0; j < t; ++j) {
      const BevHeadOutputs one = heads->ForwardStates(states[i][j].unsqueeze(0));
      EXPECT_TRUE(torch::allclose(all.segmentation[i][j], one.segmentation[0], 1e-4, 1e-5)) << i << "," << j;
      EXPECT_TRUE(torch::allclose(all.centerness[i][j], one.centerness[0], 1e-4, 1e-5)) << i << "," << j;
      EXPECT_TRUE(torch::allclose(all.offset[i][j], one.offset[0], 1e-4, 1e-5)) << i << "," << j;
      EXPECT_TRUE(torch::allclose(all.flow[i][j], one.flow[0], 1e-4, 1e-5)) << i << "," << j;
    }
  }
  // And the states really differ, so the comparison above is not between constants.
  EXPECT_FALSE(torch::allclose(all.segmentation[0][0], all.segmentation[1][2]));
}

TEST(BevHeadsTest, FieryTimeFoldingEqualsPerStateRuns) { ExpectTimeFoldingIsPerState(HeadsOptions::FIERY, 8, 8, 7); }
TEST(BevHeadsTest, TinyTimeFoldingEqualsPerStateRuns) { ExpectTimeFoldingIsPerState(HeadsOptions::TINY, 4, 6, 5); }

TEST(BevHeadsTest, WrongStateShapeThrowsWithTheShape) {
  BevHeads heads(Options(HeadsOptions::TINY, 4, 8));
  try {
    heads->forward(torch::randn({1, 3, 5, 6, 6}));
    FAIL() << "expected an error";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what_without_backtrace()).find("[B, T'+1, 4, X, Y]"), std::string::npos)
        << e.what_without_backtrace();
  }
}

}  // namespace
}  // namespace tbp::model
