// The one-file checkpoint and seeded model parts (model/).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <unistd.h>
#include <filesystem>

#include "core/plugin_api.h"
#include "core/registry.h"
#include "model/checkpoint.h"
#include "model/model_part.h"
#include "proto/model_options.pb.h"

namespace tbp::model {
namespace {

namespace fs = std::filesystem;

struct TwoLayers : torch::nn::Module {
  explicit TwoLayers(int64_t width) {
    first = register_module("first", torch::nn::Linear(4, width));
    norm = register_module("norm", torch::nn::BatchNorm1d(width));
  }
  torch::nn::Linear first{nullptr};
  torch::nn::BatchNorm1d norm{nullptr};
};

// The parts these tests write, registered as a node library registers its nodes' parts (none
// is linked here): a checkpoint knows the prefixes of the registered parts only.
StatusOr<ModulePtr> BuildTwoLayers(const google::protobuf::Message&) {
  return ModulePtr(std::make_shared<TwoLayers>(5));
}
TBP_REGISTER_MODEL_PART(CheckpointTestEncoderNode, "encoder", BuildTwoLayers);
TBP_REGISTER_MODEL_PART(CheckpointTestHeadsNode, "heads", BuildTwoLayers);

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("tbp_model_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

TEST(Checkpoint, RoundTripCopiesEveryTensorOfThePart) {
  torch::manual_seed(3);
  TwoLayers saved(5), other(5), loaded(5);
  saved.norm->running_mean.fill_(0.25);
  const std::string path = TempPath("round_trip.pt");
  ASSERT_TRUE(WriteCheckpoint(path, {{"encoder", &saved}, {"heads", &other}}).ok());
  EXPECT_FALSE(fs::exists(path + ".tmp")) << "the temporary file is renamed away";
  Status s = LoadCheckpointPart(loaded, path, "encoder");
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_TRUE(torch::equal(loaded.first->weight, saved.first->weight));
  EXPECT_TRUE(torch::equal(loaded.norm->running_mean, saved.norm->running_mean));
  EXPECT_FALSE(torch::equal(loaded.first->weight, other.first->weight));
}

TEST(Checkpoint, ReportsEveryMissingExtraAndMisShapedTensorByName) {
  TwoLayers wide(6), module(5);
  const std::string path = TempPath("mismatch.pt");
  NamedTensors tensors;
  for (auto& [name, t] : ModuleStateDict(wide)) {
    if (name != "norm.running_var") tensors.emplace_back("heads." + name, t);
  }
  tensors.emplace_back("heads.surplus", torch::zeros({2}));
  ASSERT_TRUE(WriteStateDictFile(path, tensors).ok());
  const torch::Tensor before = module.first->weight.clone();
  Status s = LoadCheckpointPart(module, path, "heads");
  ASSERT_FALSE(s.ok());
  const std::string& m = s.message();
  EXPECT_NE(m.find(path), std::string::npos) << m;
  EXPECT_NE(m.find("part 'heads'"), std::string::npos) << m;
  EXPECT_NE(m.find("norm.running_var"), std::string::npos) << "missing: " << m;
  EXPECT_NE(m.find("surplus"), std::string::npos) << "unexpected: " << m;
  EXPECT_NE(m.find("first.weight"), std::string::npos) << "mis-shaped: " << m;
  EXPECT_TRUE(torch::equal(module.first->weight, before)) << "a failed load changes nothing";
}

TEST(Checkpoint, NamesTensorsOutsideEveryPart) {
  TwoLayers module(5);
  const std::string path = TempPath("stranger.pt");
  NamedTensors tensors;
  for (auto& [name, t] : ModuleStateDict(module)) tensors.emplace_back("encoder." + name, t);
  tensors.emplace_back("optimizer.step", torch::zeros({1}));
  ASSERT_TRUE(WriteStateDictFile(path, tensors).ok());
  Status s = LoadCheckpointPart(module, path, "encoder");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find(path + ": tensors outside every model part (encoder, heads): optimizer.step; a part a "
                                    "plugin's node owns is known once the graph loads the plugin"),
            std::string::npos)
      << s.message();
}

TEST(Checkpoint, MissingFileNamesIt) {
  TwoLayers module(5);
  Status s = LoadCheckpointPart(module, "/nonexistent/model.pt", "encoder");
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("/nonexistent/model.pt"), std::string::npos);
}

TEST(Checkpoint, RejectsUnknownPartWhenWriting) {
  TwoLayers module(5);
  Status s = WriteCheckpoint(TempPath("x.pt"), {{"decoder", &module}});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("checkpoint part 'decoder' is not one of encoder, heads"), std::string::npos)
      << s.message();
}

TEST(ModelPart, SeededBuildDependsOnSeedAndPartOnly) {
  ModelPartInfo a{"A", "encoder", [](const google::protobuf::Message&) -> StatusOr<ModulePtr> {
                    return ModulePtr(std::make_shared<TwoLayers>(5));
                  }};
  ModelPartInfo b = a;
  b.part = "heads";
  const google::protobuf::Message& none = ModelInitOptions::default_instance();
  auto first = BuildSeededPart(a, none, 7);
  torch::randn({100});  // whatever happened in between
  auto again = BuildSeededPart(a, none, 7);
  auto other_seed = BuildSeededPart(a, none, 8);
  auto other_part = BuildSeededPart(b, none, 7);
  ASSERT_TRUE(first.ok() && again.ok() && other_seed.ok() && other_part.ok());
  auto weight = [](const StatusOr<ModulePtr>& m) { return m.value()->named_parameters()["first.weight"]; };
  EXPECT_TRUE(torch::equal(weight(first), weight(again)));
  EXPECT_FALSE(torch::equal(weight(first), weight(other_seed)));
  EXPECT_FALSE(torch::equal(weight(first), weight(other_part)));
}

ModelPartInfo EncoderPartOf(const std::string& node_type) { return {node_type, "encoder", BuildTwoLayers}; }

TEST(ModelPart, ARegistryEntryIsOnePartPerNodeTypeWithACheckpointSafeName) {
  ModelPartRegistry& registry = ModelPartRegistry::Global();
  // Two node types may share a part name (PoseSync and lift-splat are both "encoder").
  ASSERT_TRUE(registry.Register(EncoderPartOf("RegistryTestSharingNode")).ok());
  EXPECT_EQ(registry.Find("RegistryTestSharingNode")->part, "encoder");

  Status twice = registry.Register({"RegistryTestSharingNode", "heads", BuildTwoLayers});
  EXPECT_FALSE(twice.ok());
  EXPECT_NE(twice.message().find("node type RegistryTestSharingNode already owns model part 'encoder'; it cannot "
                                 "also own 'heads'"),
            std::string::npos)
      << twice.message();
  EXPECT_EQ(registry.Find("RegistryTestSharingNode")->part, "encoder");

  for (const std::string bad : {"", "bev.refine"}) {
    Status s = registry.Register({"RegistryTestBadNameNode", bad, BuildTwoLayers});
    EXPECT_FALSE(s.ok()) << "'" << bad << "'";
    EXPECT_NE(s.message().find("model part name '" + bad + "' must be non-empty and hold no '.'"), std::string::npos)
        << s.message();
  }
  Status no_builder = registry.Register({"RegistryTestBadNameNode", "heads", nullptr});
  EXPECT_NE(no_builder.message().find("model part 'heads' has no builder"), std::string::npos) << no_builder.message();
  EXPECT_EQ(registry.Find("RegistryTestBadNameNode"), nullptr);
  EXPECT_EQ(registry.PartNames(), (std::vector<std::string>{"encoder", "heads"}));
}

struct PluginPartNode : Node {
  static NodeContract Contract() { return NodeContract("a plugin's weighted node"); }
  Status Process(ProcessContext&) override { return OkStatus(); }
};

TEST(ModelPart, APluginRegistersItsNodeAndItsPartInOneCall) {
  PluginRegistrar registrar("libplugin_part_test.so");
  RegisterModelNode<PluginPartNode>(registrar, "PluginPartTestNode", "encoder", BuildTwoLayers);
  ASSERT_TRUE(registrar.status().ok()) << registrar.status().message();
  EXPECT_EQ(registrar.registered(),
            (std::vector<std::string>{"node PluginPartTestNode", "model part encoder of PluginPartTestNode"}));
  ASSERT_NE(NodeRegistry::Global().Find("PluginPartTestNode"), nullptr);
  EXPECT_EQ(NodeRegistry::Global().Find("PluginPartTestNode")->origin, "plugin libplugin_part_test.so");
  ASSERT_NE(ModelPartRegistry::Global().Find("PluginPartTestNode"), nullptr);
  EXPECT_EQ(ModelPartRegistry::Global().Find("PluginPartTestNode")->part, "encoder");

  // Loading it again (another library with the same node) fails, naming the node type: the
  // loader reports the registrar's first failure with the library's name.
  PluginRegistrar again("libplugin_part_test_copy.so");
  RegisterModelNode<PluginPartNode>(again, "PluginPartTestNode", "heads", BuildTwoLayers);
  EXPECT_FALSE(again.status().ok());
  EXPECT_NE(again.status().message().find("node type 'PluginPartTestNode' is registered twice"), std::string::npos)
      << again.status().message();
  EXPECT_TRUE(again.registered().empty());
  EXPECT_EQ(ModelPartRegistry::Global().Find("PluginPartTestNode")->part, "encoder");
}

}  // namespace
}  // namespace tbp::model
