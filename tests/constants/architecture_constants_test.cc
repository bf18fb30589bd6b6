// TBP-Former's architecture, constant by constant: the paper-size graphs must say what the
// paper (and the works it builds on) fix, and the modules must turn those values into the
// structure they name (Swin's shift per block, the pyramid's depths and heads per level,
// PoseSync's pillar heights and points, the per-time query and time vectors). Each value says
// who fixes it: the TBP-Former paper, BEVFormer (whose encoder PoseSync extends), Swin
// Transformer (the STPT's blocks), FIERY (the heads), or, where the paper publishes no number,
// tbp's reconstruction (docs/model.md), pinned so that it changes only knowingly. The tiny
// graph's values without parameters are pinned too (those with parameters are pinned by the
// shipped checkpoint, which refuses any other shape).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <string>
#include <vector>

#include "core/graph_config.h"
#include "model/posesync/posesync_encoder.h"
#include "model/posesync/posesync_ops.h"
#include "plugins/temporal_stpt/stpt.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"
#include "plugins/temporal_stpt/swin.h"
#include "stages/backbone/backbone_options.pb.h"
#include "stages/heads/heads_options.pb.h"
#include "stages/image_decode/image_decode_options.pb.h"
#include "stages/posesync/posesync_node.h"
#include "stages/posesync/posesync_options.pb.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"
#include "stages/temporal_model/temporal_model_options.pb.h"

namespace tbp {
namespace {

namespace fs = std::filesystem;

GraphConfig LoadGraph(const std::string& name) {
  GraphSources sources;
  sources.graph_path = (fs::path(TBP_SOURCE_DIR) / "configs" / (name + ".pbtxt")).string();
  sources.plugin_dirs.push_back(TBP_PLUGIN_DIR);
  StatusOr<GraphConfig> config = ResolveGraph(sources);
  EXPECT_TRUE(config.ok()) << config.status().message();
  return config.ok() ? *config : GraphConfig();
}

// The options of the node called `node` in `config`, as T.
template <typename T>
T NodeOptions(const GraphConfig& config, const std::string& node) {
  for (const NodeConfig& n : config.node()) {
    if (n.name() != node) continue;
    StatusOr<std::unique_ptr<google::protobuf::Message>> unpacked = UnpackNodeOptions(n);
    EXPECT_TRUE(unpacked.ok()) << node << ": " << unpacked.status().message();
    if (!unpacked.ok()) return T();
    const T* typed = dynamic_cast<const T*>(unpacked->get());
    EXPECT_NE(typed, nullptr) << node << " has options of another type";
    return typed ? *typed : T();
  }
  ADD_FAILURE() << "no node '" << node << "'";
  return T();
}

StptOptions StptOf(const TemporalModelOptions& temporal) {
  StptOptions stpt;
  EXPECT_TRUE(temporal.impl_options().UnpackTo(&stpt)) << "the temporal node's options are not StptOptions";
  return stpt;
}

template <typename R>
std::vector<int> Ints(const R& repeated) {
  return std::vector<int>(repeated.begin(), repeated.end());
}

void ExpectGrid(const BevGridOptions& grid, double half_extent, double resolution, const std::string& where) {
  EXPECT_DOUBLE_EQ(grid.x_min(), -half_extent) << where;
  EXPECT_DOUBLE_EQ(grid.x_max(), half_extent) << where;
  EXPECT_DOUBLE_EQ(grid.y_min(), -half_extent) << where;
  EXPECT_DOUBLE_EQ(grid.y_max(), half_extent) << where;
  EXPECT_DOUBLE_EQ(grid.resolution(), resolution) << where;
}

// --- The paper-size graphs -------------------------------------------------------------------

// The paper: 6 cameras at 224 x 480, ResNet-101 with an FPN of 4 levels of 256 channels,
// 3 input frames, a 200 x 200 grid of 0.5 m, 4 future frames.
TEST(ArchitectureConstants, PaperGraphsInputsBackboneAndGrid) {
  for (const std::string graph : {"tbp_former_paper", "tbp_former_paper_warp"}) {
    const GraphConfig config = LoadGraph(graph);
    const auto decode = NodeOptions<ImageDecodeOptions>(config, "decode");
    EXPECT_EQ(decode.height(), 224) << graph;
    EXPECT_EQ(decode.width(), 480) << graph;
    const auto backbone = NodeOptions<BackboneOptions>(config, "backbone");
    EXPECT_EQ(backbone.kind(), BackboneOptions::RESNET_FPN) << graph;
    EXPECT_EQ(backbone.depth(), 101) << graph;
    EXPECT_EQ(Ints(backbone.stage_indices()), (std::vector<int>{1, 2, 3})) << graph << ": C3..C5";
    EXPECT_EQ(backbone.out_channels(), 256) << graph;
    EXPECT_EQ(backbone.num_levels(), 4) << graph;
    EXPECT_EQ(NodeOptions<TemporalBufferOptions>(config, "buffer").frames(), 3) << graph;
    const auto temporal = NodeOptions<TemporalModelOptions>(config, "temporal");
    EXPECT_EQ(temporal.past_frames(), 3) << graph;
    EXPECT_EQ(temporal.future_frames(), 4) << graph;
    ExpectGrid(temporal.grid(), 50, 0.5, graph + " temporal grid");
    // FIERY's decoder and heads on the states; the HD-map head's two classes (drivable, lane).
    EXPECT_EQ(NodeOptions<HeadsOptions>(config, "heads").kind(), HeadsOptions::FIERY) << graph;
    EXPECT_EQ(NodeOptions<MapHeadOptions>(config, "map_head").classes(), 2) << graph;
  }
}

// PoseSync is BEVFormer-base's encoder on the present grid: 6 layers of 256 channels, FFN 512,
// 8 heads, 4 image levels, 8 sampling points per head and level over D = 4 pillar anchors, the
// static self-attention (4 points), dropout 0.1. The z range is BEVFormer's lidar range of
// [-5, 3] m moved to the ego origin (the lidar sits about 1.8 m up): [-3.2, 4.8] m (tbp's
// reconstruction; the paper does not state it).
TEST(ArchitectureConstants, PaperPoseSyncIsBevFormerBase) {
  const auto ps = NodeOptions<PoseSyncOptions>(LoadGraph("tbp_former_paper"), "posesync");
  ExpectGrid(ps.grid(), 50, 0.5, "posesync grid");
  EXPECT_DOUBLE_EQ(ps.z_min(), -3.2);
  EXPECT_DOUBLE_EQ(ps.z_max(), 4.8);
  EXPECT_EQ(ps.anchors(), 4);
  EXPECT_EQ(ps.embed_dims(), 256);
  EXPECT_EQ(ps.layers(), 6);
  EXPECT_EQ(ps.heads(), 8);
  EXPECT_EQ(ps.levels(), 4);
  EXPECT_EQ(ps.points(), 8);
  EXPECT_EQ(ps.ffn_dims(), 512);
  EXPECT_TRUE(ps.self_attention());
  EXPECT_EQ(ps.self_attention_points(), 4);
  EXPECT_DOUBLE_EQ(ps.dropout(), 0.1);
  EXPECT_EQ(ps.cameras(), 6);
  EXPECT_EQ(ps.image_height(), 224);
  EXPECT_EQ(ps.image_width(), 480);
  // The proto's defaults are the same values, so a graph that leaves one out gets the paper's.
  const PoseSyncOptions& d = PoseSyncOptions::default_instance();
  EXPECT_EQ(std::vector<double>({d.z_min(), d.z_max()}), std::vector<double>({-3.2, 4.8}));
  EXPECT_EQ(std::vector<int>({d.anchors(), d.embed_dims(), d.layers(), d.heads(), d.levels(), d.points(), d.ffn_dims(),
                              d.self_attention_points(), d.cameras()}),
            std::vector<int>({4, 256, 6, 8, 4, 8, 512, 4, 6}));
  // And the encoder those options build has them.
  StatusOr<model::PoseSyncEncoderConfig> encoder = stages::EncoderConfigFromOptions(ps);
  ASSERT_TRUE(encoder.ok()) << encoder.status().message();
  EXPECT_EQ(encoder->rows, 200);
  EXPECT_EQ(encoder->cols, 200);
  EXPECT_EQ(encoder->anchors, 4);
  EXPECT_EQ(encoder->layers, 6);
  EXPECT_EQ(encoder->ffn_dims, 512);
  EXPECT_EQ(encoder->self_attention_points, 4);
  EXPECT_EQ(encoder->cross.embed_dims, 256);
  EXPECT_EQ(encoder->cross.heads, 8);
  EXPECT_EQ(encoder->cross.levels, 4);
  EXPECT_EQ(encoder->cross.points, 8);
  EXPECT_DOUBLE_EQ(encoder->cross.dropout, 0.1);
}

// The STPT of the paper: a 4-level pyramid of Swin blocks with 4 x 4 windows, per-time queries
// (SLQ) and the HD-map prior on them (SPE), all the paper's; the shift of half a window and the
// MLP ratio 4 are Swin Transformer's. The widths [64, 128, 256, 512], the heads [2, 4, 8, 16]
// (head width 32), 2 blocks per level in the encoder and the decoder and drop path 0.1 are tbp's
// reconstruction; the paper does not publish them.
TEST(ArchitectureConstants, PaperStptPyramid) {
  const StptOptions stpt = StptOf(NodeOptions<TemporalModelOptions>(LoadGraph("tbp_former_paper"), "temporal"));
  EXPECT_EQ(Ints(stpt.dims()), (std::vector<int>{64, 128, 256, 512}));
  EXPECT_EQ(Ints(stpt.heads()), (std::vector<int>{2, 4, 8, 16}));
  EXPECT_EQ(Ints(stpt.encoder_depths()), (std::vector<int>{2, 2, 2, 2}));
  EXPECT_EQ(Ints(stpt.decoder_depths()), (std::vector<int>{2, 2, 2, 2}));
  EXPECT_EQ(stpt.window(), 4);
  EXPECT_FLOAT_EQ(stpt.mlp_ratio(), 4.0f);
  EXPECT_FLOAT_EQ(stpt.drop_path(), 0.1f);
  EXPECT_TRUE(stpt.separate_queries());
  EXPECT_TRUE(stpt.map_prior());
  const StptOptions& d = StptOptions::default_instance();
  EXPECT_EQ(d.window(), 4);
  EXPECT_FLOAT_EQ(d.mlp_ratio(), 4.0f);
  EXPECT_TRUE(d.separate_queries());
  EXPECT_TRUE(d.map_prior());
}

// The tiny graph (tbp's 2-core size, docs/model.md): the values that carry no parameters, so
// that the shipped checkpoint cannot pin them: images of 128 x 256, a 50 x 50 grid of 1 m,
// pillars over [-3, 5] m with 4 anchors, 3 input and 4 future frames, 4 x 4 windows.
TEST(ArchitectureConstants, TinyGraphValuesWithoutParameters) {
  const GraphConfig config = LoadGraph("tbp_former_tiny");
  const auto decode = NodeOptions<ImageDecodeOptions>(config, "decode");
  EXPECT_EQ(decode.height(), 128);
  EXPECT_EQ(decode.width(), 256);
  const auto ps = NodeOptions<PoseSyncOptions>(config, "posesync");
  ExpectGrid(ps.grid(), 25, 1.0, "posesync grid");
  EXPECT_DOUBLE_EQ(ps.z_min(), -3.0);
  EXPECT_DOUBLE_EQ(ps.z_max(), 5.0);
  EXPECT_EQ(ps.anchors(), 4);
  EXPECT_EQ(ps.image_height(), 128);
  EXPECT_EQ(ps.image_width(), 256);
  EXPECT_EQ(NodeOptions<TemporalBufferOptions>(config, "buffer").frames(), 3);
  const auto temporal = NodeOptions<TemporalModelOptions>(config, "temporal");
  EXPECT_EQ(temporal.past_frames(), 3);
  EXPECT_EQ(temporal.future_frames(), 4);
  ExpectGrid(temporal.grid(), 25, 1.0, "temporal grid");
  EXPECT_EQ(StptOf(temporal).window(), 4);
}

// --- What the modules make of them -------------------------------------------------------------

// BEVFormer's pillar anchors: z_k = z_min + 0.5 + k (Z - 1) / (D - 1), Z = z_max - z_min, i.e.
// linspace(0.5, Z - 0.5, D) above z_min; for the paper's [-3.2, 4.8] and D = 4:
// -2.7, -0.3667, 1.9667, 4.3 m, the same four at every cell.
TEST(ArchitectureConstants, PillarHeightsOfThePaperGraph) {
  const auto ps = NodeOptions<PoseSyncOptions>(LoadGraph("tbp_former_paper"), "posesync");
  model::PillarOptions pillars;
  pillars.grid.x = {ps.grid().x_min(), ps.grid().x_max(), ps.grid().resolution()};
  pillars.grid.y = {ps.grid().y_min(), ps.grid().y_max(), ps.grid().resolution()};
  pillars.z_min = ps.z_min();
  pillars.z_max = ps.z_max();
  pillars.anchors = ps.anchors();
  const at::Tensor points = model::PillarPoints(pillars);  // [D, X*Y, 3]
  ASSERT_EQ(points.sizes(), (std::vector<int64_t>{4, 40000, 3}));
  const double expected[4] = {-2.7, -2.7 + 7.0 / 3, -2.7 + 14.0 / 3, 4.3};
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(points[k][0][2].item<float>(), expected[k], 1e-5) << "anchor " << k;
    EXPECT_NEAR(points[k][39999][2].item<float>(), expected[k], 1e-5) << "anchor " << k;
  }
}

// BEVFormer's spatial cross-attention groups the points of a head and level by anchor: with 8
// points over 4 anchors each anchor gets 2 offsets, and the offsets and weights are one linear
// layer each over heads x levels x points (8 x 4 x 8 = 256 weights per query).
TEST(ArchitectureConstants, PaperCrossAttentionHasEightPointsPerHeadAndLevel) {
  const auto ps = NodeOptions<PoseSyncOptions>(LoadGraph("tbp_former_paper"), "posesync");
  StatusOr<model::PoseSyncEncoderConfig> config = stages::EncoderConfigFromOptions(ps);
  ASSERT_TRUE(config.ok()) << config.status().message();
  config->layers = 1;  // one layer is enough to look at its shapes
  config->rows = config->cols = 4;
  model::PoseSyncEncoder encoder(*config);
  const auto params = encoder->named_parameters();
  const torch::Tensor* weights = params.find("layers.0.cross_attn.attention_weights.weight");
  const torch::Tensor* offsets = params.find("layers.0.cross_attn.sampling_offsets.weight");
  ASSERT_NE(weights, nullptr) << "attention weights of the cross-attention";
  ASSERT_NE(offsets, nullptr) << "sampling offsets of the cross-attention";
  EXPECT_EQ(weights->sizes(), (std::vector<int64_t>{8 * 4 * 8, 256}));
  EXPECT_EQ(offsets->sizes(), (std::vector<int64_t>{8 * 4 * 8 * 2, 256}));
}

// Swin Transformer: the blocks of a stage alternate regular and shifted windows, block 0 not
// shifted, every odd block shifted by half a window. Checked at every block of a 4-block stage
// for windows of 4 and 8, and the stage runs each block on the windows its shift gives.
TEST(ArchitectureConstants, SwinShiftsEveryOddBlockByHalfAWindow) {
  torch::manual_seed(3);
  for (const int64_t ws : {4, 8}) {
    plugins::stpt::SwinBlockOptions block;
    block.dim = 16;
    block.heads = 2;
    block.window = ws;
    block.fused_inference = false;
    plugins::stpt::SwinStage stage(block, 4, std::vector<double>(4, 0.0));
    stage->eval();
    for (int64_t i = 0; i < 4; ++i) {
      EXPECT_EQ(stage->blocks->at<plugins::stpt::SwinBlockImpl>(i).options().shift, i % 2 == 1 ? ws / 2 : 0)
          << "window " << ws << ", block " << i;
    }
    torch::NoGradGuard no_grad;
    const int64_t side = 2 * ws + 1;  // padded to 3 windows a side, so the shifted windows differ
    const torch::Tensor x = torch::randn({1, side, side, 16});
    torch::Tensor expected = x;
    for (int64_t i = 0; i < 4; ++i) {
      expected = stage->blocks->at<plugins::stpt::SwinBlockImpl>(i).forward(
          expected, plugins::stpt::MakeWindowGeometry(side, side, ws, i % 2 == 1 ? ws / 2 : 0));
    }
    EXPECT_TRUE(torch::allclose(stage->forward(x), expected, 1e-5, 1e-6)) << "window " << ws;
  }
}

// Each level of the paper's pyramid, encoder and decoder, has the stated number of Swin blocks,
// each with that level's width, heads, 4 x 4 window and 4x MLP; the decoder reads T' + 1 = 5
// learnable queries at the coarsest level (25 x 25 cells of the 200 x 200 grid) and adds one time
// vector per output time at every level (decoder_time_embedding).
TEST(ArchitectureConstants, PaperStptLevelsHaveTheirDepthsHeadsAndQueries) {
  const auto temporal = NodeOptions<TemporalModelOptions>(LoadGraph("tbp_former_paper"), "temporal");
  model::TemporalShape shape;
  shape.bev_channels = temporal.bev_channels();
  shape.map_channels = temporal.map_channels();
  shape.state_channels = temporal.state_channels();
  shape.past_frames = temporal.past_frames();
  shape.future_frames = temporal.future_frames();
  shape.rows = shape.cols = 200;
  StatusOr<plugins::stpt::StptConfig> config = plugins::stpt::StptConfigFromOptions(StptOf(temporal), shape);
  ASSERT_TRUE(config.ok()) << config.status().message();
  plugins::stpt::StptModel model(*config);
  const std::vector<int64_t> dims = {64, 128, 256, 512}, heads = {2, 4, 8, 16};
  for (const bool decoder : {false, true}) {
    torch::nn::ModuleList& levels = decoder ? model->decoder : model->encoder;
    ASSERT_EQ(levels->size(), 4u) << (decoder ? "decoder" : "encoder") << " levels";
    for (size_t l = 0; l < 4; ++l) {
      const auto& blocks = levels->at<plugins::stpt::SwinStageImpl>(l).blocks;
      ASSERT_EQ(blocks->size(), 2u) << (decoder ? "decoder" : "encoder") << " level " << l;
      for (size_t k = 0; k < blocks->size(); ++k) {
        const plugins::stpt::SwinBlockOptions& o = blocks->at<plugins::stpt::SwinBlockImpl>(k).options();
        const std::string where = std::string(decoder ? "decoder" : "encoder") + " level " + std::to_string(l) +
                                  " block " + std::to_string(k);
        EXPECT_EQ(o.dim, dims[l]) << where;
        EXPECT_EQ(o.heads, heads[l]) << where;
        EXPECT_EQ(o.window, 4) << where;
        EXPECT_EQ(o.shift, k % 2 == 1 ? 2 : 0) << where;
        EXPECT_DOUBLE_EQ(o.mlp_ratio, 4.0) << where;
        EXPECT_EQ(o.cross_attention, decoder) << where;
      }
    }
  }
  EXPECT_EQ(model->queries.sizes(), (std::vector<int64_t>{5, 512, 25, 25}));
  ASSERT_EQ(model->decoder_time->size(), 4u);
  for (size_t l = 0; l < 4; ++l) {
    EXPECT_EQ(model->decoder_time[l].sizes(), (std::vector<int64_t>{5, dims[l]})) << "time vectors of level " << l;
  }
  EXPECT_TRUE(model->has_map_prior());
}

}  // namespace
}  // namespace tbp
