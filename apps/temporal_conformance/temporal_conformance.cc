// tbp_temporal_conformance: the contract every TemporalModel implementation must satisfy
// (model/temporal/temporal_model.h), as a program a plugin's author runs on their plugin:
//
//   tbp_temporal_conformance --plugin path/to/libmy_temporal.so [--plugin ...]
//       [--constant-future NAME] [gtest flags]
//
// Loads each plugin, then checks every TemporalModel implementation they register: output
// shape on grids no window divides, index 0 is the present and the futures are states of
// their own (NAME given with --constant-future is a baseline that repeats the present),
// determinism for a seed, gradients to every parameter, independent batch elements. Each
// plugin must register at least one implementation. Exit code 0 when everything passes.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cstring>
#include <iostream>
#include <set>
#include <string>
#include <vector>

#include "core/graph_config.h"
#include "core/plugin_loader.h"
#include "core/registry.h"
#include "model/model_part.h"
#include "model/temporal/temporal_model.h"

namespace tbp::conformance {
namespace {

struct ConformanceArgs {
  std::vector<std::string> plugins;
  std::set<std::string> constant_future;  // implementations whose futures repeat the present
};

ConformanceArgs& Args() {
  static ConformanceArgs args;
  return args;
}

// The TemporalModel implementations registered by the loaded plugins, in registration order.
std::vector<std::string>& Implementations() {
  static std::vector<std::string> names;
  return names;
}

model::TemporalShape SmallShape() {
  model::TemporalShape s;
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
std::unique_ptr<model::TemporalModel> Make(const std::string& name, const model::TemporalShape& shape,
                                           int64_t seed = 1) {
  std::unique_ptr<model::TemporalModel> model;
  Status s = model::RunSeeded("temporal", seed, [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(model,
                         CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, name, nullptr));
    return model->Build(shape);
  });
  EXPECT_TRUE(s.ok()) << name << ": " << s.message();
  return model;
}

struct Batch {
  torch::Tensor bev, map;
};
Batch RandomBatch(const model::TemporalShape& s, int64_t b) {
  return {torch::randn({b, s.past_frames, s.bev_channels, s.rows, s.cols}),
          torch::randn({b, s.map_channels, s.rows, s.cols})};
}

class Conformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    ASSERT_NE(ImplementationRegistry::Global().Find(model::kTemporalModelInterface, GetParam()), nullptr)
        << GetParam() << " is not registered";
    torch::manual_seed(0);
  }
};

TEST_P(Conformance, OutputShapeOnGridsNotDivisibleByTheWindow) {
  for (model::TemporalShape shape : {SmallShape(), [] {
                                       model::TemporalShape s = SmallShape();
                                       s.rows = 7;
                                       s.cols = 5;
                                       s.future_frames = 2;
                                       return s;
                                     }()}) {
    auto model = Make(GetParam(), shape);
    model->module()->eval();
    const Batch in = RandomBatch(shape, 2);
    const torch::Tensor out = model->Forward(in.bev, in.map);
    EXPECT_EQ(out.sizes(),
              torch::IntArrayRef({2, shape.future_frames + 1, shape.state_channels, shape.rows, shape.cols}))
        << GetParam();
    EXPECT_TRUE(torch::isfinite(out).all().item<bool>()) << GetParam();
  }
}

// Index 0 is the present: it follows the present frame, and (except for a baseline named by
// --constant-future, which repeats it) the future states are states of their own.
TEST_P(Conformance, IndexZeroIsThePresentAndFuturesAreStates) {
  const model::TemporalShape shape = SmallShape();
  auto model = Make(GetParam(), shape);
  model->module()->eval();
  const Batch in = RandomBatch(shape, 1);
  const torch::Tensor out = model->Forward(in.bev, in.map);
  if (Args().constant_future.count(GetParam())) {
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
  const model::TemporalShape shape = SmallShape();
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
  const model::TemporalShape shape = SmallShape();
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
  const model::TemporalShape shape = SmallShape();
  auto model = Make(GetParam(), shape);
  model->module()->eval();
  const Batch in = RandomBatch(shape, 3);
  const torch::Tensor together = model->Forward(in.bev, in.map);
  for (int64_t b = 0; b < 3; ++b) {
    const torch::Tensor alone = model->Forward(in.bev.narrow(0, b, 1), in.map.narrow(0, b, 1));
    EXPECT_TRUE(torch::allclose(alone[0], together[b], 1e-4, 1e-5)) << GetParam() << " batch element " << b;
  }
}

INSTANTIATE_TEST_SUITE_P(AllImplementations, Conformance, ::testing::ValuesIn(Implementations()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

// Takes --plugin and --constant-future out of argv (gtest's flags stay); false on a bad flag.
bool ParseArgs(int* argc, char** argv) {
  int kept = 1;
  for (int i = 1; i < *argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](const std::string& flag, std::string* out) {
      if (arg == flag && i + 1 < *argc) {
        *out = argv[++i];
        return true;
      }
      if (arg.rfind(flag + "=", 0) == 0) {
        *out = arg.substr(flag.size() + 1);
        return true;
      }
      return false;
    };
    std::string v;
    if (value("--plugin", &v)) {
      Args().plugins.push_back(v);
    } else if (value("--constant-future", &v)) {
      Args().constant_future.insert(v);
    } else if (arg == "--plugin" || arg == "--constant-future") {
      std::cerr << "tbp_temporal_conformance: " << arg << " needs a value\n";
      return false;
    } else {
      argv[kept++] = argv[i];
    }
  }
  *argc = kept;
  argv[kept] = nullptr;
  return true;
}

// Loads the plugins and collects what each registers under the TemporalModel interface;
// false (after saying why) when a plugin does not load or registers no temporal model.
bool LoadPlugins() {
  if (Args().plugins.empty()) {
    std::cerr << "usage: tbp_temporal_conformance --plugin <libX.so> [--plugin ...] [--constant-future NAME] "
                 "[gtest flags]\n";
    return false;
  }
  const std::string prefix = std::string(model::kTemporalModelInterface) + " ";
  bool ok = true;
  for (const std::string& path : Args().plugins) {
    StatusOr<LoadedPlugin> plugin = LoadPlugin(path, DefaultPluginDirs());
    if (!plugin.ok()) {
      std::cerr << "tbp_temporal_conformance: " << plugin.status().message() << "\n";
      ok = false;
      continue;
    }
    int found = 0;
    for (const std::string& what : plugin->registered) {
      if (what.rfind(prefix, 0) != 0) continue;
      Implementations().push_back(what.substr(prefix.size()));
      ++found;
    }
    if (found == 0) {
      std::cerr << "tbp_temporal_conformance: " << plugin->path << " registers no " << model::kTemporalModelInterface
                << " implementation\n";
      ok = false;
    }
  }
  for (const std::string& name : Args().constant_future) {
    if (std::find(Implementations().begin(), Implementations().end(), name) == Implementations().end()) {
      std::cerr << "tbp_temporal_conformance: --constant-future " << name << " is not registered by the plugins\n";
      ok = false;
    }
  }
  return ok;
}

}  // namespace
}  // namespace tbp::conformance

int main(int argc, char** argv) {
  if (!tbp::conformance::ParseArgs(&argc, argv)) return 2;
  // gtest lists and runs the parameterised tests from the implementations known at init.
  if (!tbp::conformance::LoadPlugins()) return 2;
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
