// The whole MotionNet-style model: the one-shot head's layout against an independent 1x1 conv,
// output shapes on the tiny, odd and very small grids, gradients to every parameter, batch
// independence in eval mode, option errors, and the plugin loaded through the registry.
#include <google/protobuf/any.pb.h>
#include <gtest/gtest.h>

#include <torch/torch.h>

#include "core/plugin_loader.h"
#include "core/registry.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_conv3d/conv3d_net.h"
#include "plugins/temporal_conv3d/conv3d_options.pb.h"

namespace tbp::plugins {
namespace {

using Shape = std::vector<int64_t>;

model::TemporalShape MakeShape(int64_t c_bev, int64_t c_state, int64_t rows, int64_t cols) {
  model::TemporalShape s;
  s.bev_channels = c_bev;
  s.state_channels = c_state;
  s.past_frames = 3;
  s.future_frames = 4;
  s.rows = rows;
  s.cols = cols;
  return s;
}

Conv3dNet MakeNet(const Conv3dOptions& options, const model::TemporalShape& shape) {
  auto o = Conv3dNetConfigFromOptions(options, shape);
  EXPECT_TRUE(o.ok()) << o.status();
  return Conv3dNet(*o);
}

Conv3dOptions SmallWidths() {
  Conv3dOptions o;
  for (int w : {4, 6, 8, 10}) o.add_widths(w);
  return o;
}

TEST(Conv3dNet, DefaultWidthsAreTheSmallModel) {
  auto o = Conv3dNetConfigFromOptions(Conv3dOptions::default_instance(), MakeShape(32, 32, 50, 50));
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->stpn.widths, (Shape{32, 64, 128, 256}));
  EXPECT_EQ(o->stpn.temporal_stages, 2);
  EXPECT_FALSE(o->stpn.valid_time_conv);
}

// state[:, t, c] must be channel t*C_state + c of conv1x1(head) on the STPN's output.
TEST(Conv3dNet, OneShotHeadLayout) {
  torch::manual_seed(3);
  Conv3dNet net = MakeNet(SmallWidths(), MakeShape(3, 2, 7, 6));
  net->eval();
  torch::NoGradGuard no_grad;
  torch::Tensor x = torch::randn({2, 3, 3, 7, 6});
  const torch::Tensor states = net->forward(x);
  ASSERT_EQ(states.sizes(), (Shape{2, 5, 2, 7, 6}));
  const torch::Tensor present = net->stpn->forward(x);   // [B, 4, X, Y]
  const torch::Tensor w = net->head->weight.flatten(1);  // [(T'+1)*C, 4]
  const torch::Tensor b = net->head->bias;
  for (int64_t t = 0; t < 5; ++t) {
    for (int64_t c = 0; c < 2; ++c) {
      const int64_t k = t * 2 + c;
      torch::Tensor expected = torch::zeros({2, 7, 6}) + b[k];
      for (int64_t i = 0; i < 4; ++i) expected = expected + w[k][i] * present.select(1, i);
      EXPECT_TRUE(torch::allclose(states.select(1, t).select(1, c), expected, 1e-5, 1e-6)) << t << "," << c;
    }
  }
}

TEST(Conv3dNet, ShapesOnTinyOddAndVerySmallGrids) {
  torch::manual_seed(4);
  torch::NoGradGuard no_grad;
  {  // the tiny config: C_bev 32, C_state 32, 50x50, default widths
    Conv3dNet net = MakeNet(Conv3dOptions::default_instance(), MakeShape(32, 32, 50, 50));
    net->eval();
    EXPECT_EQ(net->forward(torch::randn({1, 3, 32, 50, 50})).sizes(), (Shape{1, 5, 32, 50, 50}));
  }
  {  // paper widths (4 stages, to X/16) on an odd grid
    Conv3dOptions o;
    for (int w : {32, 64, 128, 256, 512}) o.add_widths(w);
    Conv3dNet net = MakeNet(o, MakeShape(8, 6, 13, 10));
    net->eval();
    EXPECT_EQ(net->forward(torch::randn({2, 3, 8, 13, 10})).sizes(), (Shape{2, 5, 6, 13, 10}));
  }
  for (auto [rows, cols] : {std::pair<int64_t, int64_t>{5, 5}, {1, 3}, {2, 1}}) {
    Conv3dNet net = MakeNet(SmallWidths(), MakeShape(3, 2, rows, cols));
    net->eval();
    EXPECT_EQ(net->forward(torch::randn({1, 3, 3, rows, cols})).sizes(), (Shape{1, 5, 2, rows, cols}));
  }
}

// Train mode with batch 1 on 5x5: the clamp keeps every BatchNorm above one value per channel.
TEST(Conv3dNet, TrainsOnAVerySmallGridWithBatchOne) {
  Conv3dOptions o;
  for (int w : {4, 6, 8, 10, 12}) o.add_widths(w);
  torch::manual_seed(5);
  Conv3dNet net = MakeNet(o, MakeShape(3, 2, 5, 5));
  net->train();
  torch::Tensor out;
  ASSERT_NO_THROW(out = net->forward(torch::randn({1, 3, 3, 5, 5})));
  EXPECT_EQ(out.sizes(), (Shape{1, 5, 2, 5, 5}));
  ASSERT_NO_THROW(out.square().sum().backward());

  // Why the clamp: without it (min_size 1) the fourth stage reaches 1x1 and BatchNorm refuses.
  o.set_min_size(1);
  Conv3dNet unclamped = MakeNet(o, MakeShape(3, 2, 5, 5));
  unclamped->train();
  EXPECT_THROW(unclamped->forward(torch::randn({1, 3, 3, 5, 5})), c10::Error);
}

void ExpectEveryParameterGetsAGradient(Conv3dNet net, const torch::Tensor& x) {
  net->train();
  net->zero_grad();
  torch::manual_seed(6);
  const torch::Tensor out = net->forward(x);
  (out * torch::randn(out.sizes())).sum().backward();
  for (const auto& p : net->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
}

TEST(Conv3dNet, EveryParameterGetsAGradient) {
  torch::manual_seed(7);
  ExpectEveryParameterGetsAGradient(MakeNet(SmallWidths(), MakeShape(3, 2, 12, 12)), torch::randn({2, 3, 3, 12, 12}));
  Conv3dOptions valid = SmallWidths();
  valid.set_valid_time_conv(true);
  valid.set_temporal_stages(1);  // 3 frames -> 1
  ExpectEveryParameterGetsAGradient(MakeNet(valid, MakeShape(3, 2, 13, 10)), torch::randn({2, 3, 3, 13, 10}));
  Conv3dOptions no_time = SmallWidths();
  no_time.set_temporal_stages(0);
  ExpectEveryParameterGetsAGradient(MakeNet(no_time, MakeShape(3, 2, 9, 9)), torch::randn({2, 3, 3, 9, 9}));
}

TEST(Conv3dNet, BatchElementsAreIndependentInEvalMode) {
  torch::manual_seed(8);
  Conv3dNet net = MakeNet(SmallWidths(), MakeShape(3, 2, 13, 10));
  net->eval();
  torch::NoGradGuard no_grad;
  torch::Tensor x = torch::randn({3, 3, 3, 13, 10});
  const torch::Tensor together = net->forward(x);
  for (int64_t b = 0; b < 3; ++b) {
    EXPECT_TRUE(torch::allclose(together[b], net->forward(x.slice(0, b, b + 1))[0], 1e-5, 1e-6)) << b;
  }
  torch::Tensor changed = x.clone();
  changed[0].fill_(100.0);
  EXPECT_TRUE(torch::allclose(net->forward(changed).slice(0, 1), together.slice(0, 1), 1e-5, 1e-6));
}

TEST(Conv3dNet, OptionErrorsNameTheOption) {
  const auto shape = MakeShape(3, 2, 8, 8);
  Conv3dOptions o;
  o.add_widths(4);
  auto r = Conv3dNetConfigFromOptions(o, shape);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("widths"), std::string::npos) << r.status();

  o = SmallWidths();
  o.set_temporal_stages(4);
  r = Conv3dNetConfigFromOptions(o, shape);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("temporal_stages"), std::string::npos) << r.status();

  o = SmallWidths();
  o.set_valid_time_conv(true);  // 2 temporal stages need 5 frames, the shape has 3
  r = Conv3dNetConfigFromOptions(o, shape);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("valid_time_conv"), std::string::npos) << r.status();
}

// Through the real plugin library and the registry, as TemporalModelNode does it.
TEST(Conv3dPlugin, LoadsBuildsAndIgnoresTheMapPrior) {
  auto loaded = LoadPlugin(std::string(TBP_TEST_PLUGIN_DIR) + "/libtbp_temporal_conv3d.so");
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  google::protobuf::Any any;
  any.PackFrom(SmallWidths());
  auto make = [&]() {
    auto model =
        CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, "Conv3dTemporalModel", &any);
    EXPECT_TRUE(model.ok()) << model.status();
    model::TemporalShape shape = MakeShape(3, 2, 7, 9);
    shape.map_channels = 4;
    torch::manual_seed(9);
    EXPECT_TRUE((*model)->Build(shape).ok());
    (*model)->module()->eval();
    return std::move(*model);
  };
  auto a = make();
  auto b = make();
  const auto pa = a->module()->named_parameters();
  const auto pb = b->module()->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& p : pa) EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();  // seeded build
  EXPECT_NE(pa.find("stpn.frame.0.conv.weight"), nullptr);
  EXPECT_NE(pa.find("head.bias"), nullptr);

  torch::NoGradGuard no_grad;
  torch::Tensor x = torch::randn({2, 3, 3, 7, 9});
  const torch::Tensor with_map = a->Forward(x, torch::randn({2, 4, 7, 9}));
  EXPECT_EQ(with_map.sizes(), (Shape{2, 5, 2, 7, 9}));
  EXPECT_TRUE(torch::equal(with_map, a->Forward(x, torch::Tensor())));
  EXPECT_THROW(a->Forward(torch::randn({2, 4, 3, 7, 9}), torch::Tensor()), c10::Error);  // wrong T+1

  // Build errors come back as a Status.
  auto bad =
      CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, "Conv3dTemporalModel", nullptr);
  ASSERT_TRUE(bad.ok());
  EXPECT_FALSE((*bad)->Build(MakeShape(3, 0, 7, 9)).ok());
}

}  // namespace
}  // namespace tbp::plugins
