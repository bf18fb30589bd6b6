// The StptTemporalModel plugin end to end: loaded from its shared library, created through the
// registry with typed impl_options, built and run through the TemporalModel interface.
#include <google/protobuf/any.pb.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/plugin_loader.h"
#include "core/registry.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"

namespace tbp::plugins::stpt {
namespace {

std::unique_ptr<model::TemporalModel> Create(const StptOptions& options) {
  StatusOr<LoadedPlugin> loaded = LoadPlugin(TBP_STPT_PLUGIN);
  EXPECT_TRUE(loaded.ok()) << loaded.status().message();
  google::protobuf::Any any;
  any.PackFrom(options);
  StatusOr<std::unique_ptr<model::TemporalModel>> model =
      CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, "StptTemporalModel", &any);
  EXPECT_TRUE(model.ok()) << model.status().message();
  return model.ok() ? std::move(*model) : nullptr;
}

model::TemporalShape Shape() {
  model::TemporalShape s;
  s.bev_channels = 6;
  s.map_channels = 4;
  s.state_channels = 5;
  s.past_frames = 2;
  s.future_frames = 2;
  s.rows = 9;
  s.cols = 6;
  return s;
}

TEST(StptPlugin, BuildsFromTypedOptionsAndRuns) {
  StptOptions o;
  for (int d : {8, 16, 16}) o.add_dims(d);  // three levels
  o.set_separate_queries(false);
  auto model = Create(o);
  ASSERT_NE(model, nullptr);
  torch::manual_seed(0);
  ASSERT_TRUE(model->Build(Shape()).ok());
  model->module()->eval();
  const auto params = model->module()->named_parameters();
  EXPECT_TRUE(params.contains("queries"));
  EXPECT_TRUE(params.contains("map_prior.weight"));
  EXPECT_EQ(params["queries"].sizes(), torch::IntArrayRef({1, 16, 3, 2}));  // SLQ off, 9x6 -> 5x3 -> 3x2
  torch::NoGradGuard no_grad;
  const torch::Tensor out = model->Forward(torch::randn({1, 2, 6, 9, 6}), torch::randn({1, 4, 9, 6}));
  EXPECT_EQ(out.sizes(), torch::IntArrayRef({1, 3, 5, 9, 6}));
}

TEST(StptPlugin, BuildReportsBadOptions) {
  StptOptions o;
  o.add_dims(12);
  o.add_heads(5);  // 12 % 5 != 0
  auto model = Create(o);
  ASSERT_NE(model, nullptr);
  const Status s = model->Build(Shape());
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("heads"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace tbp::plugins::stpt
