// The trainer trains the graph's own nodes: a node with weights inserted into the tiny graph
// (here a BEV residual block between the frames' gather and the heads' inputs, defined in this
// file as a user's node would be) is found on the model path, its part is trained and saved in
// the checkpoint under its registered name, and the graph's per-sample Process and the
// trainer's batched forward of the whole changed model give the same outputs. A node on the
// path without a batched forward is refused by name.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/npy.h"
#include "core/registry.h"
#include "model/batched_node.h"
#include "model/checkpoint.h"
#include "model/graph_model.h"
#include "stages/heads/heads_options.pb.h"
#include "stages/stages.h"
#include "tests/train/test_world.h"
#include "tests/train/trainer_matches_run.h"
#include "train/trainer.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

// bev + conv3x3(bev), frame by frame: weights of its own, started at a small random value so
// that the block changes the model from the first step.
class ResidualBevImpl : public torch::nn::Module {
 public:
  explicit ResidualBevImpl(int64_t channels)
      : conv(register_module("conv", torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, channels, 3).padding(1)))) {}
  torch::Tensor forward(const torch::Tensor& bev) { return bev + conv(bev); }
  torch::nn::Conv2d conv;
};

// Options: tbp.MapHeadOptions for its in_channels and init seed (a test node borrows a message).
class ResidualBevNode final : public Node, public model::BatchedNode {
 public:
  static NodeContract Contract() {
    return NodeContract("Test: a BEV residual block with weights.")
        .TensorInput("BEV", "bev: compute[T+1, C, X, Y]")
        .TensorOutput("BEV", "bev: compute[T+1, C, X, Y]")
        .Options<MapHeadOptions>()
        .Binding<MapHeadOptions>([](const MapHeadOptions& o) {
          return ContractBinding{{{"C", o.in_channels()}}, {}};
        })
        .Unlimited();
  }
  Status Open(OpenContext& ctx) override {
    const MapHeadOptions& options = ctx.Options<MapHeadOptions>();
    TBP_ASSIGN_OR_RETURN(module_, model::PrepareModelPart(ctx, "ResidualBevNode", options, options.init().seed()));
    return OkStatus();
  }
  Status Process(ProcessContext& ctx) override {
    Packet out = ctx.NewPacket();  // the runtime checked bev against the port's type
    out.message = ctx.Input("BEV").message;
    out.Add("bev", Apply(ctx.Input("BEV").Find("bev")->tensor).contiguous(), "TCXY");
    return ctx.Emit("BEV", std::move(out));
  }
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext&) override {
    return std::vector<model::TensorBatch>{{{"bev", Apply(inputs.at(0).at("bev"))}}};  // the trainer checked it
  }
  model::ModulePtr PartModule() const override { return module_; }

 private:
  at::Tensor Apply(const at::Tensor& bev) const {
    auto block = std::dynamic_pointer_cast<ResidualBevImpl>(module_);
    return model::SplitLeading(block->forward(model::MergeLeading(bev, 3)), bev, 3);
  }
  model::ModulePtr module_;
};

// The same block's place without a batched forward.
class PlainBevNode final : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("Test: passes bev through, per sample only.")
        .Input("BEV", kTensorsType, "bev")
        .Output("BEV", kTensorsType, "bev");
  }
  Status Process(ProcessContext& ctx) override { return ctx.Emit("BEV", ctx.InputPtr("BEV")); }
};

StatusOr<model::ModulePtr> BuildResidual(const google::protobuf::Message& options) {
  return model::ModulePtr(
      std::make_shared<ResidualBevImpl>(dynamic_cast<const MapHeadOptions&>(options).in_channels()));
}

TBP_REGISTER_NODE(ResidualBevNode);
TBP_REGISTER_NODE(PlainBevNode);
TBP_REGISTER_MODEL_PART(ResidualBevNode, "residual", BuildResidual);

class ModelPathTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stages::LinkBuiltinStages();
    root_ = new std::string(ScratchDir("tbp_model_path_world"));
    GenerateTestWorld(*root_, /*scenes=*/4, /*samples_per_scene=*/8, /*seed=*/7);  // 3 train scenes
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }

  // The tiny graph (identity temporal model: fast) with node `type` named "residual" reading
  // the frames' gathered bev and feeding the map head and the temporal model.
  static GraphConfig WithBlock(const std::string& type) {
    GraphSources sources;
    sources.graph_path = std::string(TBP_SOURCE_DIR) + "/configs/tbp_former_tiny.pbtxt";
    sources.overlay_paths.push_back(std::string(TBP_SOURCE_DIR) + "/configs/ablations/temporal_identity.pbtxt");
    sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
    StatusOr<GraphConfig> config = ResolveGraph(sources);
    EXPECT_TRUE(config.ok()) << config.status().message();
    NodeConfig* block = config->add_node();
    block->set_name("residual");
    block->set_type(type);
    block->add_input_stream("BEV:bev_seq");
    block->add_output_stream("BEV:bev_res");
    if (type == "ResidualBevNode") {
      MapHeadOptions options;
      options.set_in_channels(32);
      options.mutable_init()->set_seed(3);
      block->mutable_options()->PackFrom(options);
    }
    for (NodeConfig& node : *config->mutable_node()) {
      if (node.name() != "map_head" && node.name() != "temporal") continue;
      for (std::string& stream : *node.mutable_input_stream()) {
        if (stream == "BEV:bev_seq") stream = "BEV:bev_res";
      }
    }
    return *config;
  }

  static std::unique_ptr<ExampleSource> Source(const TrainableModel& model) {
    auto db = nuscenes::Database::Load(*root_, "v1.0-mini");
    EXPECT_TRUE(db.ok()) << db.status().message();
    return std::make_unique<ExampleSource>(std::shared_ptr<const nuscenes::Database>(std::move(*db)), model.spec(),
                                           AugmentationOptions());
  }

  static std::string* root_;
};
std::string* ModelPathTest::root_ = nullptr;

TEST_F(ModelPathTest, AnInsertedNodesPartIsOnThePathInGraphOrder) {
  auto model = TrainableModel::Create(WithBlock("ResidualBevNode"));
  ASSERT_TRUE(model.ok()) << model.status().message();
  std::vector<std::string> parts;
  for (const auto& [name, module] : (*model)->Parts()) parts.push_back(name);
  EXPECT_EQ(parts, (std::vector<std::string>{"backbone", "encoder", "residual", "map_head", "temporal", "heads"}));
}

TEST_F(ModelPathTest, InitCheckpointWritesThePartsInTheTrainersOrder) {
  // The block is appended to the config after the heads: both orders are the graph's
  // topological one, not the config's.
  const GraphConfig config = WithBlock("ResidualBevNode");
  auto built = model::BuildGraphModel(config);
  ASSERT_TRUE(built.ok()) << built.status().message();
  std::vector<std::string> written;
  for (const model::GraphModelPart& p : *built) written.push_back(p.part + "@" + p.node_name);
  EXPECT_EQ(written, (std::vector<std::string>{"backbone@backbone", "encoder@posesync", "residual@residual",
                                               "map_head@map_head", "temporal@temporal", "heads@heads"}));
}

TEST_F(ModelPathTest, TrainingThroughTheCopiedPresentIsRefused) {
  GraphConfig config = WithBlock("ResidualBevNode");
  for (NodeConfig& node : *config.mutable_node()) {
    if (node.name() != "heads") continue;
    HeadsOptions options;
    ASSERT_TRUE(node.options().UnpackTo(&options));
    options.set_copy_present(true);
    node.mutable_options()->PackFrom(options);
  }
  auto model = TrainableModel::Create(config);
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto source = Source(**model);
  auto samples = source->SplitSamples("train", 1);
  ASSERT_TRUE(samples.ok());
  auto example = source->Load(samples->at(0), AugmentationDraw());
  ASSERT_TRUE(example.ok()) << example.status().message();
  try {
    (*model)->Forward(Collate({*example}).inputs);
    ADD_FAILURE() << "the forward ran through heads.copy_present";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what_without_backtrace())
                  .find("node 'heads' (HeadsNode): heads.copy_present is an "
                        "evaluation baseline"),
              std::string::npos)
        << e.what_without_backtrace();
  }
}

TEST_F(ModelPathTest, TheGraphAndTheTrainerComputeTheChangedModelAlike) {
  const GraphConfig config = WithBlock("ResidualBevNode");
  const std::string out = ScratchDir("tbp_model_path_run");
  fs::remove_all(out);
  StatusOr<ValidatedGraph> graph = BuildGraph(config);
  ASSERT_TRUE(graph.ok()) << graph.status().message();
  RunParams params;
  params.output_dir = out;
  params.values = {{"dataroot", *root_}, {"version", "v1.0-mini"}, {"split", "train"}};
  const RunResult run = RunGraph(*graph, params);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  ASSERT_EQ(run.failed_count(), 0);

  auto model = TrainableModel::Create(config);  // seeded, as the run was
  ASSERT_TRUE(model.ok()) << model.status().message();
  ExpectTrainerMatchesRun(**model, *Source(**model), out, 2, 1e-4);
  fs::remove_all(out);
}

TEST_F(ModelPathTest, TrainingChangesTheInsertedNodesWeightsAndSavesThem) {
  TrainSettings s;
  s.graph = WithBlock("ResidualBevNode");
  s.options.set_epochs(1);
  s.options.set_max_steps(2);
  s.options.set_batch_size(1);
  s.options.set_threads(1);
  s.options.set_val_max_samples(1);
  s.options.mutable_optimizer()->set_learning_rate(1e-2);
  s.options.mutable_optimizer()->set_warmup_steps(0);
  s.dataroot = *root_;
  s.version = "v1.0-mini";
  s.split = "train";
  s.out = ScratchDir("tbp_model_path_train");
  fs::remove_all(s.out);
  auto summary = Train(s);
  ASSERT_TRUE(summary.ok()) << summary.status().message();

  auto seeded = TrainableModel::Create(s.graph);
  ASSERT_TRUE(seeded.ok()) << seeded.status().message();
  auto trained = model::ReadCheckpoint(summary->checkpoint);
  ASSERT_TRUE(trained.ok()) << trained.status().message();
  int residual_tensors = 0;
  double moved = 0;
  for (const auto& [part, module] : (*seeded)->Parts()) {
    if (part != "residual") continue;
    for (const auto& item : module->named_parameters()) {
      for (const auto& [key, value] : **trained) {
        if (key != "residual." + item.key()) continue;
        ++residual_tensors;
        moved = std::max(moved, (value - item.value()).abs().max().template item<double>());
      }
    }
  }
  EXPECT_EQ(residual_tensors, 2);  // conv.weight, conv.bias
  EXPECT_GT(moved, 1e-4);
  // The trained checkpoint loads back into the changed graph's nodes.
  auto reloaded = TrainableModel::Create(s.graph, summary->checkpoint);
  ASSERT_TRUE(reloaded.ok()) << reloaded.status().message();
  fs::remove_all(s.out);
}

TEST_F(ModelPathTest, ANodeOnThePathWithoutABatchedForwardIsNamed) {
  auto model = TrainableModel::Create(WithBlock("PlainBevNode"));
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("node 'residual' (PlainBevNode) is on the model path from the decoder to "
                                          "the heads but has no batched forward"),
            std::string::npos)
      << model.status().message();
}

}  // namespace
}  // namespace tbp::train
