// Every base graph x ablation overlay pair of configs/ builds its whole model and runs one seeded
// forward at a reduced grid and image size, giving the shapes the heads, the losses and the
// writers expect (no dataset needed). The pairs come from the folder itself, so a new overlay
// is covered without editing this test:
//   bases     the four TBP-Former graphs, each also on its own;
//   overlays  configs/ablations/*.pbtxt of the base's size: X_paper.pbtxt is the paper twin of
//             X.pbtxt (then X is tiny-only), anything else fits both sizes; bev_* overlays swap
//             the PoseSync encoder, so they go on the PoseSync bases only.
// The reduction sets every BEV grid of the graph to 12 x 10 cells (non-square, at each grid's own
// resolution; 12 x 12 where the buffer warps, which needs a square grid) and every image size to
// 64 x 128.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "core/graph_config.h"
#include "data/synthetic/camera_rig.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"
#include "proto/model_options.pb.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"
#include "stages/temporal_model/temporal_model_options.pb.h"
#include "train/trainable_model.h"

namespace tbp::train {
namespace {

namespace fs = std::filesystem;
namespace pb = google::protobuf;

constexpr int kRows = 12, kCols = 10, kImageHeight = 64, kImageWidth = 128;

struct Pair {
  std::string base, overlay;  // overlay empty: the base on its own
};

std::string PairName(const ::testing::TestParamInfo<Pair>& info) {
  std::string name = fs::path(info.param.base).stem().string() + "__" +
                     (info.param.overlay.empty() ? "alone" : fs::path(info.param.overlay).stem().string());
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

std::vector<Pair> Pairs() {
  const fs::path configs = fs::path(TBP_SOURCE_DIR) / "configs";
  std::set<std::string> overlays;
  for (const auto& entry : fs::directory_iterator(configs / "ablations")) {
    if (entry.path().extension() == ".pbtxt") overlays.insert(entry.path().stem().string());
  }
  std::vector<Pair> pairs;
  for (const std::string base :
       {"tbp_former_tiny", "tbp_former_paper", "tbp_former_tiny_warp", "tbp_former_paper_warp"}) {
    const bool paper = base.find("_paper") != std::string::npos;
    const bool posesync = base.find("_warp") == std::string::npos;
    const std::string base_path = (configs / (base + ".pbtxt")).string();
    pairs.push_back({base_path, ""});
    for (const std::string& o : overlays) {
      const bool paper_twin = o.size() > 6 && o.compare(o.size() - 6, 6, "_paper") == 0;
      const bool has_paper_twin = overlays.count(o + "_paper") > 0;
      if (paper ? has_paper_twin : paper_twin) continue;
      if (o.rfind("bev_", 0) == 0 && !posesync) continue;
      pairs.push_back({base_path, (configs / "ablations" / (o + ".pbtxt")).string()});
    }
  }
  return pairs;
}

// The grid's columns after the reduction: a WARP buffer rotates about the grid centre, which is
// the rotation about the ego on a square grid only (its Open refuses any other).
int ReducedCols(const GraphConfig& config) {
  for (const NodeConfig& node : config.node()) {
    TemporalBufferOptions buffer;
    if (node.options().UnpackTo(&buffer) && buffer.mode() == TemporalBufferOptions::WARP) return kRows;
  }
  return kCols;
}

// Shrinks every BevGridOptions in a message (singular fields at any depth; the graphs have no
// repeated ones) to kRows x `cols` cells around the ego and every image size to kImageHeight x
// kImageWidth.
void Reduce(pb::Message* m, int cols) {
  const pb::Descriptor* d = m->GetDescriptor();
  const pb::Reflection* r = m->GetReflection();
  if (d->full_name() == "tbp.BevGridOptions") {
    auto* grid = static_cast<BevGridOptions*>(m);
    const double res = grid->resolution();
    grid->set_x_min(-res * kRows / 2);
    grid->set_x_max(res * kRows / 2);
    grid->set_y_min(-res * cols / 2);
    grid->set_y_max(res * cols / 2);
    return;
  }
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE && !f->is_repeated() && r->HasField(*m, f)) {
      Reduce(r->MutableMessage(m, f), cols);
    } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_INT32 && !f->is_repeated()) {
      const bool decode = d->full_name() == "tbp.ImageDecodeOptions";
      if (f->name() == "image_height" || (decode && f->name() == "height")) r->SetInt32(m, f, kImageHeight);
      if (f->name() == "image_width" || (decode && f->name() == "width")) r->SetInt32(m, f, kImageWidth);
    }
  }
}

GraphConfig ReducedGraph(const Pair& p) {
  GraphSources sources;
  sources.graph_path = p.base;
  if (!p.overlay.empty()) sources.overlay_paths.push_back(p.overlay);
  sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
  StatusOr<GraphConfig> config = ResolveGraph(sources);
  EXPECT_TRUE(config.ok()) << config.status().message();
  if (!config.ok()) return GraphConfig();
  const int cols = ReducedCols(*config);
  for (NodeConfig& node : *config->mutable_node()) {
    if (!node.has_options()) continue;
    StatusOr<std::unique_ptr<pb::Message>> options = UnpackNodeOptions(node);
    EXPECT_TRUE(options.ok()) << node.name() << ": " << options.status().message();
    if (!options.ok()) continue;
    Reduce(options->get(), cols);
    node.mutable_options()->PackFrom(**options);
  }
  return *config;
}

// One sample of F frames from the nuScenes rig scaled to the reduced image (the 1600x900 rig
// resized to 128 wide, its top rows cropped to 64), the ego standing still.
ModelInputs RigInputs(const ModelSpec& spec) {
  const int64_t frames = spec.frames, cameras = 6;
  const int scaled_height = kImageWidth * 900 / 1600;
  const std::vector<synthetic::CameraModel> rig = synthetic::MakeNuScenesRig(kImageWidth, scaled_height);
  ModelInputs in;
  torch::manual_seed(3);
  in.images = torch::randn({1, frames, cameras, 3, kImageHeight, kImageWidth});
  in.intrinsics = torch::zeros({1, frames, cameras, 3, 3});
  in.sensor_to_ego = torch::zeros({1, frames, cameras, 4, 4});
  for (int64_t c = 0; c < cameras; ++c) {
    Eigen::Matrix3d k = rig[c].K;
    k(1, 2) -= scaled_height - kImageHeight;
    const Eigen::Matrix4d e = rig[c].sensor_to_ego.matrix();
    for (int64_t f = 0; f < frames; ++f) {
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) in.intrinsics[0][f][c][i][j] = k(i, j);
      }
      for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) in.sensor_to_ego[0][f][c][i][j] = e(i, j);
      }
    }
  }
  in.ego_to_global = torch::eye(4).expand({1, frames, cameras, 4, 4}).contiguous();
  in.bev_to_global = torch::eye(4, torch::kDouble).expand({1, frames, 4, 4}).contiguous();
  return in;
}

class AblationPairTest : public ::testing::TestWithParam<Pair> {};

TEST_P(AblationPairTest, BuildsAndGivesTheShapesTheHeadsExpect) {
  const GraphConfig config = ReducedGraph(GetParam());
  ASSERT_GT(config.node_size(), 0);
  const int cols = ReducedCols(config);
  StatusOr<std::unique_ptr<TrainableModel>> model = TrainableModel::Create(config);
  ASSERT_TRUE(model.ok()) << model.status().message();
  const ModelSpec& spec = (*model)->spec();
  ASSERT_EQ(spec.grid.rows(), kRows);
  ASSERT_EQ(spec.grid.cols(), cols);
  (*model)->Train(false);
  torch::NoGradGuard no_grad;
  const ModelOutputs out = (*model)->Forward(RigInputs(spec));
  const int64_t times = spec.future_frames + 1;
  EXPECT_EQ(times, 5);
  const std::pair<const torch::Tensor*, int64_t> heads[] = {
      {&out.heads.segmentation, 2}, {&out.heads.centerness, 1}, {&out.heads.offset, 2}, {&out.heads.flow, 2}};
  for (const auto& [t, channels] : heads) {
    EXPECT_EQ(t->sizes(), torch::IntArrayRef({1, times, channels, kRows, cols}));
    EXPECT_TRUE(torch::isfinite(*t).all().item<bool>());
  }
  EXPECT_EQ(out.hdmap_logits.sizes(), torch::IntArrayRef({1, 2, kRows, cols}));
  EXPECT_TRUE(torch::isfinite(out.hdmap_logits).all().item<bool>());
  // The seeded model's outputs depend on its input: the segmentation is not constant.
  EXPECT_GT(out.heads.segmentation.std().item<double>(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Configs, AblationPairTest, ::testing::ValuesIn(Pairs()), PairName);

TEST(AblationPairs, CoverEveryOverlayOnItsSizes) {
  // Each overlay in the folder is paired with at least one base, and each paper twin with the
  // paper PoseSync base.
  const std::vector<Pair> pairs = Pairs();
  for (const auto& entry : fs::directory_iterator(fs::path(TBP_SOURCE_DIR) / "configs" / "ablations")) {
    if (entry.path().extension() != ".pbtxt") continue;
    const std::string path = entry.path().string();
    EXPECT_TRUE(std::any_of(pairs.begin(), pairs.end(), [&](const Pair& p) { return p.overlay == path; })) << path;
  }
  const std::string warp_paper = (fs::path(TBP_SOURCE_DIR) / "configs" / "ablations" / "bev_warp_paper.pbtxt").string();
  const std::string paper = (fs::path(TBP_SOURCE_DIR) / "configs" / "tbp_former_paper.pbtxt").string();
  EXPECT_TRUE(std::any_of(pairs.begin(), pairs.end(),
                          [&](const Pair& p) { return p.overlay == warp_paper && p.base == paper; }));
  EXPECT_GE(pairs.size(), 30u);
}

// The STPT overlays set only their switches: on the paper base its widths stay the paper's.
TEST(AblationPairs, StptOverlaysKeepTheBasesWidths) {
  GraphSources sources;
  sources.graph_path = (fs::path(TBP_SOURCE_DIR) / "configs" / "tbp_former_paper.pbtxt").string();
  sources.overlay_paths = {
      (fs::path(TBP_SOURCE_DIR) / "configs" / "ablations" / "temporal_stpt_no_slq.pbtxt").string()};
  sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
  StatusOr<GraphConfig> config = ResolveGraph(sources);
  ASSERT_TRUE(config.ok()) << config.status().message();
  for (const NodeConfig& node : config->node()) {
    if (node.name() != "temporal") continue;
    StatusOr<std::unique_ptr<pb::Message>> unpacked = UnpackNodeOptions(node);
    ASSERT_TRUE(unpacked.ok()) << unpacked.status().message();
    const auto& temporal = dynamic_cast<const TemporalModelOptions&>(**unpacked);
    StptOptions stpt;
    ASSERT_TRUE(temporal.impl_options().UnpackTo(&stpt));
    EXPECT_EQ(std::vector<int>(stpt.dims().begin(), stpt.dims().end()), (std::vector<int>{64, 128, 256, 512}));
    EXPECT_EQ(std::vector<int>(stpt.heads().begin(), stpt.heads().end()), (std::vector<int>{2, 4, 8, 16}));
    EXPECT_FALSE(stpt.separate_queries());
    return;
  }
  FAIL() << "no temporal node";
}

}  // namespace
}  // namespace tbp::train
