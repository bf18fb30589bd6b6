// Conformance of every TemporalModel implementation (issue 5): each temporal-model plugin in
// the build's lib folder is loaded, and every implementation registered under the interface
// must satisfy the contract of stages/temporal/temporal_model.h.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <set>

#include "core/plugin_loader.h"
#include "core/registry.h"
#include "stages/model/model_part.h"
#include "stages/temporal/temporal_model.h"

namespace tbp::stages {
namespace {

namespace fs = std::filesystem;

// The implementations the project ships; a new plugin must be added here (and so gets tested).
const std::vector<std::string>& Expected() {
  static const std::vector<std::string> names = {"IdentityTemporalModel", "StptTemporalModel", "GruTemporalModel",
                                                 "Conv3dTemporalModel"};
  return names;
}

void LoadTemporalPlugins() {
  static bool loaded = [] {
    for (const auto& entry : fs::directory_iterator(TBP_PLUGIN_DIR)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("libtbp_temporal_", 0) == 0 && entry.path().extension() == ".so") {
        StatusOr<LoadedPlugin> p = LoadPlugin(entry.path().string());
        if (!p.ok()) ADD_FAILURE() << p.status().message();
      }
    }
    return true;
  }();
  (void)loaded;
}

TemporalShape SmallShape() {
  TemporalShape s;
  s.bev_channels = 8;
  s.map_channels = 8;
  s.state_channels = 8;
  s.past_frames = 3;
  s.future_frames = 4;
  s.rows = 10;  // not a multiple of the 4x4 window, nor of 2^3
  s.cols = 13;
  return s;
}

// Built with the seeded generator exactly as TemporalModelNode builds it.
std::unique_ptr<TemporalModel> Make(const std::string& name, const TemporalShape& shape, int64_t seed = 1) {
  std::unique_ptr<TemporalModel> model;
  Status s = RunSeeded("temporal", seed, [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(model, CreateImplementationAs<TemporalModel>(kTemporalModelInterface, name, nullptr));
    return model->Build(shape);
  });
  EXPECT_TRUE(s.ok()) << name << ": " << s.message();
  return model;
}

struct Batch {
  torch::Tensor bev, map;
};
Batch RandomBatch(const TemporalShape& s, int64_t b) {
  return {torch::randn({b, s.past_frames, s.bev_channels, s.rows, s.cols}), torch::randn({b, s.map_channels, s.rows, s.cols})};
}

TEST(TemporalConformance, EveryShippedImplementationIsRegistered) {
  LoadTemporalPlugins();
  std::set<std::string> registered;
  for (const ImplementationInfo* info : ImplementationRegistry::Global().List(kTemporalModelInterface)) {
    registered.insert(info->name);
  }
  for (const std::string& name : Expected()) EXPECT_TRUE(registered.count(name)) << name << " not registered";
  for (const std::string& name : registered) {
    EXPECT_NE(std::find(Expected().begin(), Expected().end(), name), Expected().end())
        << name << " is registered but not in this suite's list: add it";
  }
}

class Conformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    LoadTemporalPlugins();
    ASSERT_NE(ImplementationRegistry::Global().Find(kTemporalModelInterface, GetParam()), nullptr)
        << GetParam() << " is not registered";
    torch::manual_seed(0);
  }
};

TEST_P(Conformance, OutputShapeOnGridsNotDivisibleByTheWindow) {
  for (TemporalShape shape : {SmallShape(), [] {
         TemporalShape s = SmallShape();
         s.rows = 7;
         s.cols = 5;
         s.future_frames = 2;
         return s;
       }()}) {
    auto model = Make(GetParam(), shape);
    model->module()->eval();
    const Batch in = RandomBatch(shape, 2);
    const torch::Tensor out = model->Forward(in.bev, in.map);
    EXPECT_EQ(out.sizes(), torch::IntArrayRef({2, shape.future_frames + 1, shape.state_channels, shape.rows, shape.cols}))
        << GetParam();
    EXPECT_TRUE(torch::isfinite(out).all().item<bool>()) << GetParam();
  }
}

// Index 0 is the present: it follows the present frame, and (except for the identity
// baseline, which repeats it) the future states are states of their own.
TEST_P(Conformance, IndexZeroIsThePresentAndFuturesAreStates) {
  const TemporalShape shape = SmallShape();
  auto model = Make(GetParam(), shape);
  model->module()->eval();
  const Batch in = RandomBatch(shape, 1);
  const torch::Tensor out = model->Forward(in.bev, in.map);
  if (GetParam() == "IdentityTemporalModel") {
    for (int64_t t = 1; t <= shape.future_frames; ++t) EXPECT_TRUE(torch::equal(out.select(1, t), out.select(1, 0)));
  } else {
    // Distinct by more than float noise. A model may start with equal times (STPT's zero
    // queries with decoder_skip) as long as they are not tied by construction: with its
    // parameters moved off their initial values, as training moves them, they differ.
    torch::Tensor moved = out;
    if ((out.select(1, shape.future_frames) - out.select(1, 0)).abs().max().item<double>() < 1e-3) {
      torch::NoGradGuard no_grad;
      for (torch::Tensor& p : model->module()->parameters()) p.add_(torch::randn_like(p) * 0.1);
      moved = model->Forward(in.bev, in.map);
    }
    EXPECT_GT((moved.select(1, shape.future_frames) - moved.select(1, 0)).abs().max().item<double>(), 1e-3)
        << GetParam();
  }
  // The present frame drives the output: changing it changes state 0.
  Batch changed = in;
  changed.bev = in.bev.clone();
  changed.bev.select(1, shape.past_frames - 1).add_(1.0);
  EXPECT_FALSE(torch::allclose(model->Forward(changed.bev, changed.map).select(1, 0), out.select(1, 0))) << GetParam();
}

TEST_P(Conformance, DeterministicForASeed) {
  const TemporalShape shape = SmallShape();
  auto a = Make(GetParam(), shape, 5), b = Make(GetParam(), shape, 5), c = Make(GetParam(), shape, 6);
  a->module()->eval();
  b->module()->eval();
  c->module()->eval();
  const Batch in = RandomBatch(shape, 1);
  const torch::Tensor out = a->Forward(in.bev, in.map);
  EXPECT_TRUE(torch::equal(out, b->Forward(in.bev, in.map))) << GetParam();
  EXPECT_TRUE(torch::equal(out, a->Forward(in.bev, in.map))) << GetParam() << ": two calls differ in eval mode";
  EXPECT_FALSE(torch::equal(out, c->Forward(in.bev, in.map))) << GetParam() << ": the seed changes nothing";
}

TEST_P(Conformance, GradientsReachEveryParameter) {
  const TemporalShape shape = SmallShape();
  auto model = Make(GetParam(), shape);
  model->module()->train();
  const Batch in = RandomBatch(shape, 2);
  // A loss that weights every output element differently, so no symmetry cancels a gradient.
  const torch::Tensor out = model->Forward(in.bev, in.map);
  (out * torch::randn_like(out)).sum().backward();
  int64_t checked = 0;
  for (const auto& item : model->module()->named_parameters()) {
    if (!item.value().requires_grad()) continue;
    ++checked;
    const torch::Tensor g = item.value().grad();
    ASSERT_TRUE(g.defined()) << GetParam() << ": no gradient for " << item.key();
    EXPECT_GT(g.abs().sum().item<double>(), 0) << GetParam() << ": zero gradient for " << item.key();
  }
  EXPECT_GT(checked, 0) << GetParam() << " has no trainable parameters";
}

TEST_P(Conformance, BatchElementsAreIndependent) {
  const TemporalShape shape = SmallShape();
  auto model = Make(GetParam(), shape);
  model->module()->eval();
  const Batch in = RandomBatch(shape, 3);
  const torch::Tensor together = model->Forward(in.bev, in.map);
  for (int64_t b = 0; b < 3; ++b) {
    const torch::Tensor alone = model->Forward(in.bev.narrow(0, b, 1), in.map.narrow(0, b, 1));
    EXPECT_TRUE(torch::allclose(alone[0], together[b], 1e-4, 1e-5)) << GetParam() << " batch element " << b;
  }
}

INSTANTIATE_TEST_SUITE_P(AllImplementations, Conformance, ::testing::ValuesIn(Expected()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

}  // namespace
}  // namespace tbp::stages
