// The trainer on a small generated world (the tiny graph with the identity temporal model, so
// a step takes well under a second): one optimiser step lowers the loss on a fixed batch; a
// run stopped and resumed reaches exactly the parameters of one that ran straight; a short
// run lowers the validation loss; a missing image stops training naming the sample and the
// file; the BEV rotation augmentation turns labels and BEV frame together; the camera zoom
// moves the intrinsics with the crop.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/npy.h"
#include "model/backbone/state_dict_io.h"
#include "stages/stages.h"
#include "tests/train/test_world.h"
#include "tests/train/trainer_matches_run.h"
#include "train/trainer.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;

class TrainerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    stages::LinkBuiltinStages();
    root_ = new std::string(ScratchDir("tbp_trainer_world"));
    GenerateTestWorld(*root_, /*scenes=*/4, /*samples_per_scene=*/10, /*seed=*/5);  // 3 train scenes, 1 val scene
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }

  static GraphConfig TinyGraph(const std::string& temporal_overlay = "temporal_identity.pbtxt") {
    GraphSources sources;
    sources.graph_path = std::string(TBP_SOURCE_DIR) + "/configs/tbp_former_tiny.pbtxt";
    if (!temporal_overlay.empty())
      sources.overlay_paths.push_back(std::string(TBP_SOURCE_DIR) + "/configs/ablations/" + temporal_overlay);
    sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
    StatusOr<GraphConfig> config = ResolveGraph(sources);
    EXPECT_TRUE(config.ok()) << config.status().message();
    return *config;
  }

  static TrainOptions FastOptions() {
    TrainOptions o;
    o.set_epochs(1);
    o.set_batch_size(1);
    o.set_threads(1);  // one intra-op thread: bit-exact reruns
    o.set_prefetch(2);
    o.mutable_optimizer()->set_learning_rate(1e-3);
    o.mutable_optimizer()->set_backbone_lr_multiplier(1.0);
    return o;
  }

  TrainSettings Settings(const std::string& name, const TrainOptions& options) const {
    TrainSettings s;
    s.graph = TinyGraph();
    s.options = options;
    s.dataroot = *root_;
    s.version = "v1.0-mini";
    s.split = "train";
    s.out = ScratchDir("tbp_trainer_" + name);
    fs::remove_all(s.out);
    return s;
  }

  static std::unique_ptr<ExampleSource> Source(const TrainableModel& model, const AugmentationOptions& aug = {}) {
    auto db = nuscenes::Database::Load(*root_, "v1.0-mini");
    EXPECT_TRUE(db.ok()) << db.status().message();
    return std::make_unique<ExampleSource>(std::shared_ptr<const nuscenes::Database>(std::move(*db)), model.spec(),
                                           aug);
  }

  static std::string* root_;
};
std::string* TrainerTest::root_ = nullptr;

// Data-parallel training splits a batch across ranks: that is only exact when a sample's
// outputs do not depend on the other samples of its batch (batch norm aside, which the ranks
// synchronise). Eval mode, so batch norm uses its running statistics.
TEST_F(TrainerTest, ABatchsOutputsAreItsSamplesOutputsSideBySide) {
  auto model = TrainableModel::Create(TinyGraph(""));
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto source = Source(**model);
  auto samples = source->SplitSamples("train", 2);
  ASSERT_TRUE(samples.ok());
  std::vector<TrainingExample> examples;
  for (nuscenes::Row row : *samples) examples.push_back(*source->Load(row, AugmentationDraw()));
  (*model)->Train(false);
  torch::NoGradGuard no_grad;
  const ModelOutputs both = (*model)->Forward(Collate(examples).inputs);
  for (int i = 0; i < 2; ++i) {
    const ModelOutputs one = (*model)->Forward(Collate({examples[i]}).inputs);
    for (const auto& [name, a, b] : {std::tuple{"segmentation", both.heads.segmentation, one.heads.segmentation},
                                     std::tuple{"centerness", both.heads.centerness, one.heads.centerness},
                                     std::tuple{"offset", both.heads.offset, one.heads.offset},
                                     std::tuple{"flow", both.heads.flow, one.heads.flow},
                                     std::tuple{"hdmap", both.hdmap_logits, one.hdmap_logits}}) {
      EXPECT_LT((a.slice(0, i, i + 1) - b).abs().max().item<double>(), 1e-4) << name << " of sample " << i;
    }
  }
}

// The model is composed twice: tbp run builds it as a flow graph from the config, tbp train
// chains the same parts in TrainableModel. On the shipped checkpoint both must give the same
// heads for the same sample (float rounding apart: the graph runs the fused inference paths), so
// a weight trained is a weight the graph runs. The graph's side is pinned on its own by
// tests/pinned (tbp_pinned_outputs).
TEST_F(TrainerTest, TrainersForwardEqualsTheGraphsOutputsOnTheShippedModel) {
  const GraphConfig config = TinyGraph("");  // PoseSync + STPT, as shipped
  const std::string checkpoint = std::string(TBP_SOURCE_DIR) + "/models/tiny_tbp_former.pt";
  const std::string out = ScratchDir("tbp_trainer_graph");
  fs::remove_all(out);
  StatusOr<ValidatedGraph> graph = BuildGraph(config);
  ASSERT_TRUE(graph.ok()) << graph.status().message();
  RunParams params;
  params.output_dir = out;
  params.values = {{"dataroot", *root_}, {"version", "v1.0-mini"}, {"split", "train"}, {"checkpoint", checkpoint}};
  const RunResult run = RunGraph(*graph, params);
  ASSERT_TRUE(run.status.ok()) << run.status.message();
  ASSERT_EQ(run.failed_count(), 0);

  auto model = TrainableModel::Create(config);
  ASSERT_TRUE(model.ok()) << model.status().message();
  ASSERT_TRUE((*model)->Load(checkpoint).ok());
  ExpectTrainerMatchesRun(**model, *Source(**model), out, 3, 1e-4);
  fs::remove_all(out);
}

TEST_F(TrainerTest, OneOptimizerStepLowersTheLossOnAFixedBatch) {
  auto model = TrainableModel::Create(TinyGraph());
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto source = Source(**model);
  auto samples = source->SplitSamples("train", 2);
  ASSERT_TRUE(samples.ok());
  ASSERT_EQ(samples->size(), 2u);
  std::vector<TrainingExample> examples;
  for (nuscenes::Row row : *samples) {
    auto ex = source->Load(row, AugmentationDraw());
    ASSERT_TRUE(ex.ok()) << ex.status().message();
    examples.push_back(*ex);
  }
  const Batch batch = Collate(examples);
  EXPECT_EQ(batch.inputs.images.sizes(), torch::IntArrayRef({2, 3, 6, 3, 128, 256}));
  EXPECT_EQ(batch.segmentation.sizes(), torch::IntArrayRef({2, 5, 50, 50}));
  LossOptions loss_options;
  LossWeighting weighting(true, 1.0);
  auto total_loss = [&] {
    torch::manual_seed(0);
    return weighting->forward(ComputeLossTerms((*model)->Forward(batch.inputs), batch, loss_options));
  };
  std::vector<torch::Tensor> params = (*model)->OtherParameters();
  for (const auto& p : (*model)->BackboneParameters()) params.push_back(p);
  for (const auto& p : weighting->parameters()) params.push_back(p);
  torch::optim::AdamW optimizer(params, torch::optim::AdamWOptions(1e-3).weight_decay(0.01));
  const torch::Tensor before = total_loss();
  optimizer.zero_grad();
  before.backward();
  optimizer.step();
  const double after = total_loss().item<double>();
  EXPECT_LT(after, before.item<double>()) << "before " << before.item<double>() << ", after " << after;
}

TEST_F(TrainerTest, ResumedRunReachesTheParametersOfAStraightRun) {
  TrainOptions options = FastOptions();
  options.set_max_steps(4);
  TrainSettings straight = Settings("straight", options);
  auto a = Train(straight);
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->steps, 4);

  TrainSettings interrupted = Settings("interrupted", options);
  interrupted.stop_after_steps = 2;
  auto b1 = Train(interrupted);
  ASSERT_TRUE(b1.ok()) << b1.status().message();
  EXPECT_EQ(b1->steps, 2);
  interrupted.stop_after_steps = 0;
  interrupted.resume = true;
  auto b2 = Train(interrupted);
  ASSERT_TRUE(b2.ok()) << b2.status().message();
  EXPECT_EQ(b2->resumed_from, 2);
  EXPECT_EQ(b2->steps, 4);

  auto pa = model::ReadStateDictFile(straight.out + "/checkpoint.pt");
  auto pb = model::ReadStateDictFile(interrupted.out + "/checkpoint.pt");
  ASSERT_TRUE(pa.ok() && pb.ok());
  ASSERT_EQ(pa->size(), pb->size());
  int64_t compared = 0;
  for (size_t i = 0; i < pa->size(); ++i) {
    ASSERT_EQ((*pa)[i].first, (*pb)[i].first);
    EXPECT_TRUE(torch::equal((*pa)[i].second, (*pb)[i].second)) << (*pa)[i].first << " differs after resuming";
    ++compared;
  }
  EXPECT_GT(compared, 50);
  // The resumed log has each step once, and its losses are the straight run's.
  auto read_log = [](const std::string& dir) {
    std::vector<nlohmann::json> lines;
    std::ifstream in(dir + "/train_log.jsonl");
    for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
    return lines;
  };
  const auto la = read_log(straight.out), lb = read_log(interrupted.out);
  ASSERT_EQ(la.size(), 4u);
  ASSERT_EQ(lb.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(lb[i]["step"], i + 1);
    EXPECT_EQ(la[i]["loss"].get<double>(), lb[i]["loss"].get<double>()) << "step " << i + 1;
    EXPECT_EQ(la[i]["lr"].get<double>(), lb[i]["lr"].get<double>()) << "step " << i + 1;
  }
  // The same options are required to resume.
  TrainOptions other = options;
  other.set_seed(9);
  TrainSettings mismatch = interrupted;
  mismatch.options = other;
  auto c = Train(mismatch);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("was written with seed 1, this run has 9"), std::string::npos)
      << c.status().message();
}

TEST_F(TrainerTest, ShortTrainingLowersTheValidationLoss) {
  TrainOptions options = FastOptions();
  options.set_epochs(3);  // 12 train samples -> 36 steps
  options.set_val_split("val");
  TrainSettings settings = Settings("short", options);
  auto model = TrainableModel::Create(settings.graph);
  ASSERT_TRUE(model.ok());
  auto source = Source(**model);
  auto val = source->SplitSamples("val", 0);
  ASSERT_TRUE(val.ok());
  ASSERT_EQ(val->size(), 4u);
  auto before = ValidationLoss(**model, *source, *val, options);
  ASSERT_TRUE(before.ok()) << before.status().message();
  std::vector<EpochRecord> epochs;
  settings.on_epoch_end = [&](const EpochRecord& r) {
    epochs.push_back(r);
    return OkStatus();
  };
  auto summary = Train(settings);
  ASSERT_TRUE(summary.ok()) << summary.status().message();
  EXPECT_EQ(summary->steps, 36);
  ASSERT_EQ(epochs.size(), 3u);
  EXPECT_TRUE(epochs.back().has_validation);
  EXPECT_EQ(epochs.back().validation.samples, 4);
  EXPECT_LT(summary->last_validation.total, before->total)
      << "validation loss before " << before->total << ", after " << summary->last_validation.total;
  EXPECT_LT(summary->last_validation.segmentation, before->segmentation);
  // val_log.jsonl has one line per epoch.
  std::ifstream in(settings.out + "/val_log.jsonl");
  int lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  EXPECT_EQ(lines, 3);
}

TEST_F(TrainerTest, MissingImageStopsTrainingNamingTheSampleAndTheFile) {
  const std::string copy = ScratchDir("tbp_trainer_broken_world");
  fs::remove_all(copy);
  fs::copy(*root_, copy, fs::copy_options::recursive);
  auto db = nuscenes::Database::Load(copy, "v1.0-mini");
  ASSERT_TRUE(db.ok());
  const nuscenes::Row scene = (*db)->FindSceneByName("scene-0061");
  ASSERT_NE(scene, nuscenes::kNoRow);
  const nuscenes::Row sample = (*db)->SceneSamples(scene)[3];
  const std::string image = (*db)->FilePath(*(*db)->Camera(sample, 1).sample_data).value();
  ASSERT_TRUE(fs::remove(image));
  TrainOptions options = FastOptions();
  options.set_max_steps(50);
  TrainSettings settings = Settings("broken", options);
  settings.dataroot = copy;
  auto result = Train(settings);
  ASSERT_FALSE(result.ok());
  // Whichever sample's window needs the frame first fails, named by its token.
  EXPECT_EQ(result.status().message().rfind("sample '", 0), 0u) << result.status().message();
  EXPECT_NE(result.status().message().find(image), std::string::npos) << result.status().message();
  fs::remove_all(copy);
}

TEST_F(TrainerTest, BevRotationTurnsLabelsAndTheBevFrameTogether) {
  auto model = TrainableModel::Create(TinyGraph());
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto source = Source(**model);
  auto samples = source->SplitSamples("train", 0);
  ASSERT_TRUE(samples.ok());
  const nuscenes::Row row = (*samples)[2];
  AugmentationDraw turn;
  turn.bev_rotation_rad = M_PI / 2;
  auto plain = source->Load(row, AugmentationDraw());
  auto turned = source->Load(row, turn);
  ASSERT_TRUE(plain.ok() && turned.ok());
  // Turning the frame +90 degrees: the new x axis is the old y axis, so new cell (i, j) is
  // old cell (49 - j, i), a clockwise rot90 of the map. Cell centres map onto cell centres, but
  // the polygon fill's edge rule is not rotation-symmetric, so box borders may differ by a
  // pixel: the turned labels must overlap the clockwise map far better than any other.
  auto iou = [](const torch::Tensor& a, const torch::Tensor& b) {
    const double inter = (a.gt(0) & b.gt(0)).sum().item<double>(), uni = (a.gt(0) | b.gt(0)).sum().item<double>();
    return inter / std::max(1.0, uni);
  };
  const torch::Tensor seg0 = plain->segmentation[0], seg1 = turned->segmentation[0];
  ASSERT_GT(seg0.sum().item<int64_t>(), 20) << "the present frame has too few vehicle pixels to compare";
  const double cw = iou(seg1, torch::rot90(seg0, -1, {0, 1})), ccw = iou(seg1, torch::rot90(seg0, 1, {0, 1}));
  EXPECT_GT(cw, 0.6) << "ccw " << ccw;
  EXPECT_LT(ccw, 0.3);
  EXPECT_LT(iou(seg1, seg0), 0.3);
  for (int m = 0; m < 2; ++m) {
    const torch::Tensor map0 = plain->hdmap[m], map1 = turned->hdmap[m];
    EXPECT_GT(iou(map1, torch::rot90(map0, -1, {0, 1})), 0.8) << "map layer " << m;
    EXPECT_GT(iou(map1, torch::rot90(map0, -1, {0, 1})), iou(map1, torch::rot90(map0, 1, {0, 1})) + 0.1)
        << "map layer " << m;
  }
  // The model's BEV frame turns with it: G' = G * Rz(90 deg), the images stay.
  const torch::Tensor g0 = plain->bev_to_global[2], g1 = turned->bev_to_global[2];
  EXPECT_NEAR(g1[0][0].item<double>(), g0[0][1].item<double>(), 1e-9);
  EXPECT_NEAR(g1[0][1].item<double>(), -g0[0][0].item<double>(), 1e-9);
  EXPECT_TRUE(torch::allclose(g1.select(1, 3), g0.select(1, 3)));
  EXPECT_TRUE(torch::equal(turned->images, plain->images));
}

TEST_F(TrainerTest, CameraZoomMovesTheIntrinsicsWithTheCrop) {
  auto model = TrainableModel::Create(TinyGraph());
  ASSERT_TRUE(model.ok()) << static_cast<int>(model.status().code()) << " " << model.status().message();
  auto source = Source(**model);
  auto samples = source->SplitSamples("train", 1);
  ASSERT_TRUE(samples.ok());
  AugmentationDraw zoom;
  zoom.crops.assign(6, CameraCrop{1.25, 0.0, 1.0});  // 25 % larger, leftmost crop, bottom rows
  auto plain = source->Load((*samples)[0], AugmentationDraw());
  auto zoomed = source->Load((*samples)[0], zoom);
  ASSERT_TRUE(plain.ok() && zoomed.ok());
  const torch::Tensor k0 = plain->intrinsics[0][1], k1 = zoomed->intrinsics[0][1];
  // fx, fy scale by the zoom; with the leftmost crop, cx does too (no pixels cut on the left).
  EXPECT_NEAR(k1[0][0].item<float>() / k0[0][0].item<float>(), 1.25, 1e-5);
  EXPECT_NEAR(k1[1][1].item<float>() / k0[1][1].item<float>(), 1.25, 1e-5);
  EXPECT_NEAR(k1[0][2].item<float>(), k0[0][2].item<float>() * 1.25, 1e-3);
  EXPECT_FALSE(torch::equal(zoomed->images[0][1], plain->images[0][1]));
  EXPECT_TRUE(torch::equal(zoomed->segmentation, plain->segmentation));
}

}  // namespace
}  // namespace tbp::train
