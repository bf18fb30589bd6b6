// The whole GRU temporal model (plugins/temporal_gru/gru_temporal_net.h) and its plugin:
// shapes on the tiny and an odd grid, state 0 = the present s0, futures move, every
// parameter gets a gradient, batch independence, seeding, options and the loaded plugin.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <google/protobuf/any.pb.h>

#include <set>
#include <string>

#include "core/plugin_loader.h"
#include "core/registry.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_gru/gru_temporal_net.h"

namespace tbp::plugins::gru {
namespace {

// The tiny config's temporal widths (docs/model.md): C_bev = C_state = 32, T+1 = 3, T' = 4.
model::TemporalShape TinyShape(int64_t rows, int64_t cols) {
  model::TemporalShape s;
  s.bev_channels = 32;
  s.map_channels = 32;
  s.state_channels = 32;
  s.past_frames = 3;
  s.future_frames = 4;
  s.rows = rows;
  s.cols = cols;
  return s;
}

GruNetOptions Resolved(const model::TemporalShape& shape, const GruOptions& options = GruOptions()) {
  StatusOr<GruNetOptions> r = GruNetConfigFromOptions(options, shape);
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.value();
}

// A small model for the checks that need gradients or several forwards.
GruNetOptions Small() {
  model::TemporalShape s = TinyShape(6, 5);
  s.bev_channels = 5;
  s.state_channels = 6;
  s.future_frames = 3;
  GruOptions o;
  o.set_latent_channels(3);
  o.set_gru_blocks(2);
  o.set_res_layers(2);
  return Resolved(s, o);
}

TEST(GruOptionsTest, DefaultsAndResolution) {
  const GruNetOptions net = Resolved(TinyShape(50, 50));
  EXPECT_EQ(net.latent_channels, 32);
  EXPECT_EQ(net.gru_blocks, 3);
  EXPECT_EQ(net.res_layers, 3);
  EXPECT_EQ(net.temporal_blocks, 2);  // 0 = (T+1) - 1
  EXPECT_TRUE(net.pyramid_pooling);
  GruOptions o;
  o.set_temporal_blocks(1);
  EXPECT_EQ(Resolved(TinyShape(50, 50), o).temporal_blocks, 1);

  model::TemporalShape bad = TinyShape(8, 8);
  bad.state_channels = 1;
  EXPECT_FALSE(GruNetConfigFromOptions(GruOptions(), bad).ok());
  bad = TinyShape(8, 8);
  bad.future_frames = 0;
  EXPECT_FALSE(GruNetConfigFromOptions(GruOptions(), bad).ok());
  o.set_gru_blocks(0);
  EXPECT_FALSE(GruNetConfigFromOptions(o, TinyShape(8, 8)).ok());
}

TEST(GruTemporalNetTest, ShapesOnTinyAndOddGrids) {
  torch::manual_seed(21);
  GruTemporalNet net(Resolved(TinyShape(50, 50)));
  net->eval();
  torch::NoGradGuard no_grad;
  EXPECT_EQ(net(torch::randn({1, 3, 32, 50, 50})).sizes(), (std::vector<int64_t>{1, 5, 32, 50, 50}));
  // No grid size is baked into the weights: the same module runs on 13 x 10.
  EXPECT_EQ(net(torch::randn({2, 3, 32, 13, 10})).sizes(), (std::vector<int64_t>{2, 5, 32, 13, 10}));
}

TEST(GruTemporalNetTest, StateZeroIsThePresentAndTheGruMovesOn) {
  torch::manual_seed(22);
  GruTemporalNet net(Small());
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor bev = torch::randn({2, 3, 5, 13, 10});
  const torch::Tensor states = net(bev);
  ASSERT_EQ(states.sizes(), (std::vector<int64_t>{2, 4, 6, 13, 10}));
  const torch::Tensor s0 = net->Present(bev);
  EXPECT_TRUE(torch::equal(states.select(1, 0), s0));
  EXPECT_TRUE(torch::equal(s0, net->temporal->ForwardAllTimes(bev).select(2, 2)));
  for (int64_t t = 1; t < 4; ++t) {
    EXPECT_FALSE(torch::allclose(states.select(1, t), s0, 1e-3, 1e-3)) << "t = " << t;
    EXPECT_FALSE(torch::allclose(states.select(1, t), states.select(1, t - 1), 1e-3, 1e-3)) << "t = " << t;
  }
  // The futures are the FuturePrediction of the learned step inputs from h0 = s0.
  const torch::Tensor futures = net->future(net->FutureInputs(2, 13, 10), s0);
  EXPECT_TRUE(torch::allclose(states.slice(1, 1), futures, 1e-6, 1e-6));
  // Every batch element and cell gets step t's embedding.
  const torch::Tensor inputs = net->FutureInputs(2, 13, 10);
  EXPECT_TRUE(torch::equal(inputs[1][2].select(1, 7).select(1, 3), net->future_input[2].flatten()));
}

TEST(GruTemporalNetTest, EveryParameterGetsAGradient) {
  torch::manual_seed(23);
  GruTemporalNet net(Small());
  net->train();
  const torch::Tensor bev = torch::randn({2, 3, 5, 7, 6}, torch::requires_grad());
  const torch::Tensor states = net(bev);
  (states * torch::randn_like(states)).sum().backward();
  int count = 0;
  for (const auto& p : net->named_parameters()) {
    ++count;
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
  EXPECT_GT(count, 50);
  // The oldest frame reaches the output (through the causal blocks).
  EXPECT_GT(bev.grad().select(1, 0).abs().sum().item<double>(), 0.0);
}

TEST(GruTemporalNetTest, BatchElementsAreIndependentInEval) {
  torch::manual_seed(24);
  GruTemporalNet net(Small());
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor bev = torch::randn({2, 3, 5, 7, 6});
  const torch::Tensor both = net(bev);
  for (int64_t b = 0; b < 2; ++b) {
    EXPECT_TRUE(torch::allclose(both[b], net(bev.slice(0, b, b + 1))[0], 1e-5, 1e-5)) << "b = " << b;
  }
}

TEST(GruTemporalNetTest, SameSeedSameWeightsAndNames) {
  torch::manual_seed(25);
  GruTemporalNet a(Small());
  torch::manual_seed(25);
  GruTemporalNet b(Small());
  const auto pa = a->named_parameters(), pb = b->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  std::set<std::string> names;
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pa[i].key(), pb[i].key());
    EXPECT_TRUE(torch::equal(pa[i].value(), pb[i].value())) << pa[i].key();
    names.insert(pa[i].key());
  }
  for (const char* name :
       {"temporal.reduce.weight", "temporal.reduce.bias", "temporal.blocks.1.paths.0.1.conv.weight",
        "temporal.blocks.0.pyramid.conv.conv.weight", "temporal.blocks.0.aggregation.bn.weight", "future_input",
        "future.spatial_grus.1.conv_update.weight", "future.spatial_grus.0.conv_state_tilde.conv.weight",
        "future.res_blocks.1.1.conv_up_project.weight"}) {
    EXPECT_TRUE(names.count(name)) << name;
  }
  EXPECT_FALSE(names.count("temporal.blocks.2.paths.0.1.conv.weight"));  // T+1 = 3: two blocks
  EXPECT_EQ(a->future_input.sizes(), (std::vector<int64_t>{3, 3, 1, 1}));
}

TEST(GruPluginTest, LoadsRegistersAndRuns) {
  StatusOr<LoadedPlugin> loaded = LoadPlugin(TBP_GRU_PLUGIN_PATH);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  const ImplementationInfo* info =
      ImplementationRegistry::Global().Find(model::kTemporalModelInterface, "GruTemporalModel");
  ASSERT_NE(info, nullptr);
  ASSERT_NE(info->options_prototype, nullptr);
  EXPECT_EQ(info->options_prototype->GetDescriptor()->full_name(), "tbp.GruOptions");

  GruOptions options;
  options.set_gru_blocks(1);
  options.set_res_layers(1);
  google::protobuf::Any any;
  any.PackFrom(options);
  auto model = CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, "GruTemporalModel", &any);
  ASSERT_TRUE(model.ok()) << model.status().message();
  model::TemporalShape shape = TinyShape(13, 10);
  shape.bev_channels = 5;
  shape.state_channels = 6;
  ASSERT_TRUE(model.value()->Build(shape).ok());
  std::set<std::string> names;
  for (const auto& p : model.value()->module()->named_parameters()) names.insert(p.key());
  EXPECT_TRUE(names.count("future.spatial_grus.0.conv_reset.weight"));
  EXPECT_FALSE(names.count("future.spatial_grus.1.conv_reset.weight"));  // gru_blocks = 1
  model.value()->module()->eval();
  torch::NoGradGuard no_grad;
  EXPECT_EQ(model.value()->Forward(torch::randn({1, 3, 5, 13, 10}), torch::randn({1, 32, 13, 10})).sizes(),
            (std::vector<int64_t>{1, 5, 6, 13, 10}));

  // Defaults when the config gives no options; a bad shape is an error from Build.
  auto defaults =
      CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, "GruTemporalModel", nullptr);
  ASSERT_TRUE(defaults.ok()) << defaults.status().message();
  shape.state_channels = 1;
  EXPECT_FALSE(defaults.value()->Build(shape).ok());
}

}  // namespace
}  // namespace tbp::plugins::gru
