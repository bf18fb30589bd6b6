// Every model part at the tiny config's sizes computes on a GPU what it computes on the CPU:
// one seeded module kept on the CPU and an equal copy moved to CUDA (as a run with
// executor.device "cuda" holds it) take the same inputs, and the outputs agree to 1e-4 of their
// largest magnitude with TF32 off. Parts with a CPU-only fast path (PoseSync's fused inference,
// the Swin blocks' window kernel) run it enabled on the GPU copy, in eval mode without
// autograd, so the tests also show that the fast path steps aside for CUDA tensors; the CPU
// copy runs its module forward, the reference both paths are tested against. The PoseSync
// encoder's parameter gradients are compared too (float64, so only the devices differ).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <functional>
#include <utility>
#include <vector>

#include "model/backbone/tiny_backbone.h"
#include "model/heads/bev_decoder.h"
#include "model/lift_splat/lift_splat.h"
#include "model/posesync/posesync_encoder.h"
#include "plugins/temporal_conv3d/conv3d_net.h"
#include "plugins/temporal_conv3d/conv3d_options.pb.h"
#include "plugins/temporal_gru/gru_temporal_net.h"
#include "plugins/temporal_stpt/stpt.h"
#include "tests/gpu/gpu_test_util.h"

namespace tbp {
namespace {

using gpu_testing::CpuAndCuda;
using gpu_testing::Cuda;
using gpu_testing::CudaTest;
using gpu_testing::ExpectMatches;

// The tiny config (configs/tbp_former_tiny.pbtxt): 128 x 256 images of 6 cameras, C = 32,
// a 50 x 50 BEV grid of 1 m, T+1 = 3 past frames, T' = 4 futures.
constexpr int64_t kCameras = 6, kChannels = 32, kCells = 50, kPast = 3, kFuture = 4;
constexpr int64_t kImageHeight = 128, kImageWidth = 256;

model::TemporalShape TinyTemporalShape() {
  model::TemporalShape s;
  s.bev_channels = kChannels;
  s.map_channels = kChannels;
  s.state_channels = kChannels;
  s.past_frames = kPast;
  s.future_frames = kFuture;
  s.rows = kCells;
  s.cols = kCells;
  return s;
}

geometry::BevGrid TinyGrid() {
  geometry::BevGrid g;
  g.x = {-25.0, 25.0, 1.0};
  g.y = {-25.0, 25.0, 1.0};
  return g;
}

using TemporalForward = std::function<torch::Tensor(const torch::Tensor& bev_seq, const torch::Tensor& map_feat)>;

// A temporal model's forward on the CPU and on CUDA: bev_seq [1, T+1, C, X, Y] and map_feat
// [1, C, X, Y] in, [1, T'+1, C, X, Y] out.
void ExpectTemporalMatches(const TemporalForward& cpu, const TemporalForward& cuda, const char* what) {
  torch::manual_seed(7);
  const torch::Tensor bev = torch::randn({1, kPast, kChannels, kCells, kCells});
  const torch::Tensor map = torch::randn({1, kChannels, kCells, kCells});
  torch::NoGradGuard no_grad;
  const torch::Tensor expected = cpu(bev, map);
  ASSERT_EQ(expected.sizes(), torch::IntArrayRef({1, kFuture + 1, kChannels, kCells, kCells}));
  ExpectMatches(expected, cuda(Cuda(bev), Cuda(map)), what);
}

TEST_F(CudaTest, TinyBackbone) {
  auto [cpu, cuda] = CpuAndCuda<model::TinyBackbone>([] { return model::TinyBackbone(kChannels); }, 1);
  torch::manual_seed(2);
  const torch::Tensor images = torch::randn({2, 3, kImageHeight, kImageWidth});
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor> expected = cpu->forward(images);
  const std::vector<torch::Tensor> got = cuda->forward(Cuda(images));
  ASSERT_EQ(expected.size(), 2u);
  ASSERT_EQ(got.size(), 2u);
  ExpectMatches(expected[0], got[0], "level 0 (16 x 32)");
  ExpectMatches(expected[1], got[1], "level 1 (8 x 16)");
}

model::PoseSyncEncoderConfig TinyPoseSync() {
  model::PoseSyncEncoderConfig c;
  c.rows = kCells;
  c.cols = kCells;
  c.cameras = kCameras;
  c.anchors = 4;
  c.layers = 2;
  c.ffn_dims = 64;
  c.self_attention = true;
  c.self_attention_points = 4;
  c.cross.embed_dims = kChannels;
  c.cross.heads = 4;
  c.cross.levels = 2;
  c.cross.points = 4;
  c.cross.dropout = 0.0;
  return c;
}

struct PoseSyncInputs {
  std::vector<torch::Tensor> feats;
  torch::Tensor ref, mask;

  PoseSyncInputs To(c10::Device device, at::ScalarType dtype) const {
    PoseSyncInputs out;
    for (const torch::Tensor& f : feats) out.feats.push_back(f.to(device, dtype));
    out.ref = ref.to(device, dtype);
    out.mask = mask.to(device);
    return out;
  }
};

// The tiny backbone's two levels, locations reaching past the image, and hit masks where a
// query is seen by no camera, by one or by several.
PoseSyncInputs MakePoseSyncInputs(const model::PoseSyncEncoderConfig& c, uint64_t seed) {
  torch::manual_seed(seed);
  PoseSyncInputs in;
  for (const auto& [h, w] : std::vector<std::pair<int64_t, int64_t>>{{16, 32}, {8, 16}}) {
    in.feats.push_back(torch::randn({1, c.cameras, c.cross.embed_dims, h, w}));
  }
  const int64_t q = c.rows * c.cols;
  in.ref = torch::rand({1, c.cameras, q, c.anchors, 2}) * 1.4 - 0.2;
  in.mask = (torch::rand({1, c.cameras, q, c.anchors}) < 0.3) &
            (torch::rand({1, c.cameras, q, 1}) < 0.4).expand({1, c.cameras, q, c.anchors});
  return in;
}

TEST_F(CudaTest, PoseSyncEncoderForward) {
  const model::PoseSyncEncoderConfig config = TinyPoseSync();
  auto [cpu, cuda] = CpuAndCuda<model::PoseSyncEncoder>([&] { return model::PoseSyncEncoder(config); }, 3);
  cpu->set_fused_inference(false);  // the module's forward, the reference of both paths
  const PoseSyncInputs in = MakePoseSyncInputs(config, 4);
  const PoseSyncInputs on_gpu = in.To(torch::kCUDA, torch::kFloat);
  torch::NoGradGuard no_grad;  // with fused_inference on: the fused path must step aside on CUDA
  const torch::Tensor expected = cpu->forward(in.feats, in.ref, in.mask);
  ASSERT_EQ(expected.sizes(), torch::IntArrayRef({1, kChannels, kCells, kCells}));
  ExpectMatches(expected, cuda->forward(on_gpu.feats, on_gpu.ref, on_gpu.mask), "bev");
}

// The backward through the self- and cross-attention's CUDA kernel and every layer: each
// parameter's gradient, in float64.
TEST_F(CudaTest, PoseSyncEncoderParameterGradients) {
  const model::PoseSyncEncoderConfig config = TinyPoseSync();
  auto [cpu, cuda] =
      CpuAndCuda<model::PoseSyncEncoder>([&] { return model::PoseSyncEncoder(config); }, 5, torch::kDouble);
  const PoseSyncInputs in = MakePoseSyncInputs(config, 6).To(torch::kCPU, torch::kDouble);
  const PoseSyncInputs on_gpu = in.To(torch::kCUDA, torch::kDouble);
  const torch::Tensor go = torch::randn({1, kChannels, kCells, kCells}, torch::kDouble);
  (cpu->forward(in.feats, in.ref, in.mask) * go).sum().backward();
  (cuda->forward(on_gpu.feats, on_gpu.ref, on_gpu.mask) * Cuda(go)).sum().backward();
  const auto gpu_parameters = cuda->named_parameters();
  for (const auto& p : cpu->named_parameters()) {
    ExpectMatches(p.value().grad(), gpu_parameters[p.key()].grad(), "grad of " + p.key());
  }
}

// Six cameras around the ego at 60 degree steps (a few degrees off the axes, off-centre, and
// with non-integer intrinsics, so no frustum point sits on a cell boundary where the last bit
// of a device's float64 rounding could move it across).
std::pair<torch::Tensor, torch::Tensor> RingOfCameras() {
  torch::Tensor k = torch::zeros({1, kCameras, 3, 3});
  torch::Tensor e = torch::zeros({1, kCameras, 4, 4});
  for (int64_t cam = 0; cam < kCameras; ++cam) {
    const double yaw = 0.07 + cam * M_PI / 3, c = std::cos(yaw), s = std::sin(yaw);
    // Camera axes in the ego frame: x right, y down, z forward along the yaw.
    const double r[3][3] = {{s, 0, c}, {-c, 0, s}, {0, -1, 0}};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) e[0][cam][i][j] = r[i][j];
    }
    e[0][cam][0][3] = 0.7 * c + 0.13;
    e[0][cam][1][3] = 0.7 * s - 0.07;
    e[0][cam][2][3] = 1.53;
    e[0][cam][3][3] = 1.0;
    k[0][cam][0][0] = 127.3;
    k[0][cam][1][1] = 127.3;
    k[0][cam][0][2] = 128.4;
    k[0][cam][1][2] = 63.7;
    k[0][cam][2][2] = 1.0;
  }
  return {k, e};
}

TEST_F(CudaTest, LiftSplat) {
  model::LiftSplatConfig config;  // the tiny 'Warp' config (configs/tbp_former_tiny_warp.pbtxt)
  config.in_channels = kChannels;
  config.context_channels = kChannels;
  config.depth_min = 1.0;
  config.depth_max = 33.0;
  config.depth_step = 1.0;
  config.grid = TinyGrid();
  config.image_height = kImageHeight;
  config.image_width = kImageWidth;
  auto [cpu, cuda] = CpuAndCuda<model::LiftSplat>([&] { return model::LiftSplat(config); }, 8);
  torch::manual_seed(9);
  const torch::Tensor feats = torch::randn({1, kCameras, kChannels, 16, 32});
  const auto [k, e] = RingOfCameras();
  torch::NoGradGuard no_grad;
  const torch::Tensor expected = cpu->forward(feats, k, e);
  ASSERT_EQ(expected.sizes(), torch::IntArrayRef({1, kChannels, kCells, kCells}));
  ExpectMatches(expected, cuda->forward(Cuda(feats), Cuda(k), Cuda(e)), "bev, calibration on the GPU");
  ExpectMatches(expected, cuda->forward(Cuda(feats), k, e), "bev, calibration on the host");
}

// The tiny config's STPT, and the variant with a fixed time encoding (a registered buffer
// that module->to() moves) and no map prior.
plugins::stpt::StptConfig StptConfigOf(bool tiny) {
  StptOptions o;
  for (int d : {32, 32, 64, 64}) o.add_dims(d);
  for (int h : {2, 2, 4, 4}) o.add_heads(h);
  o.set_window(4);
  o.set_mlp_ratio(4);
  o.set_drop_path(0.1f);  // eval mode: identity on both devices
  o.set_separate_queries(tiny);
  o.set_map_prior(tiny);
  o.set_decoder_skip(true);
  o.set_decoder_time_embedding(tiny);
  o.set_decoder_skip_motion(tiny);
  StatusOr<plugins::stpt::StptConfig> c = plugins::stpt::StptConfigFromOptions(o, TinyTemporalShape());
  EXPECT_TRUE(c.ok()) << c.status().message();
  return *c;
}

TEST_F(CudaTest, StptTemporalModel) {
  for (bool tiny : {true, false}) {
    SCOPED_TRACE(tiny ? "tiny config" : "time encoding, no map prior");
    const plugins::stpt::StptConfig config = StptConfigOf(tiny);
    plugins::stpt::StptConfig reference_config = config;
    reference_config.fused_inference = false;  // the CPU copy runs the blocks' module forward
    torch::manual_seed(10);
    plugins::stpt::StptModel cpu(reference_config);
    gpu_testing::Perturb(*cpu);
    plugins::stpt::StptModel cuda(config);
    gpu_testing::CopyState(*cpu, *cuda);
    cuda->to(torch::kCUDA);
    cpu->eval();
    cuda->eval();
    ExpectTemporalMatches([&](const torch::Tensor& b, const torch::Tensor& m) { return cpu->forward(b, m); },
                          [&](const torch::Tensor& b, const torch::Tensor& m) { return cuda->forward(b, m); },
                          "states");
  }
}

TEST_F(CudaTest, GruTemporalModel) {
  StatusOr<plugins::gru::GruNetOptions> options =
      plugins::gru::GruNetConfigFromOptions(GruOptions(), TinyTemporalShape());
  ASSERT_TRUE(options.ok()) << options.status().message();
  // Held by name, not by structured binding: C++17 lambdas cannot capture those.
  const auto nets =
      CpuAndCuda<plugins::gru::GruTemporalNet>([&] { return plugins::gru::GruTemporalNet(*options); }, 11);
  plugins::gru::GruTemporalNet cpu = nets.first, cuda = nets.second;
  ExpectTemporalMatches([&](const torch::Tensor& b, const torch::Tensor&) { return cpu->forward(b); },
                        [&](const torch::Tensor& b, const torch::Tensor&) { return cuda->forward(b); }, "states");
}

TEST_F(CudaTest, Conv3dTemporalModel) {
  StatusOr<plugins::Conv3dNetOptions> options =
      plugins::Conv3dNetConfigFromOptions(Conv3dOptions::default_instance(), TinyTemporalShape());
  ASSERT_TRUE(options.ok()) << options.status().message();
  const auto nets = CpuAndCuda<plugins::Conv3dNet>([&] { return plugins::Conv3dNet(*options); }, 12);
  plugins::Conv3dNet cpu = nets.first, cuda = nets.second;
  ExpectTemporalMatches([&](const torch::Tensor& b, const torch::Tensor&) { return cpu->forward(b); },
                        [&](const torch::Tensor& b, const torch::Tensor&) { return cuda->forward(b); }, "states");
}

TEST_F(CudaTest, MapHead) {
  auto [cpu, cuda] = CpuAndCuda<model::HdMapHead>([] { return model::HdMapHead(kChannels, kChannels, 2); }, 13);
  torch::manual_seed(14);
  const torch::Tensor bev = torch::randn({1, kChannels, kCells, kCells});
  torch::NoGradGuard no_grad;
  const model::HdMapOutputs expected = cpu->forward(bev);
  const model::HdMapOutputs got = cuda->forward(Cuda(bev));
  ExpectMatches(expected.map_feat, got.map_feat, "map_feat");
  ExpectMatches(expected.logits, got.logits, "logits");
}

// The tiny heads, and FIERY's decoder (bilinear upsampling to odd skip sizes: 50 -> 25 -> 13).
TEST_F(CudaTest, BevHeads) {
  for (HeadsOptions::Kind kind : {HeadsOptions::TINY, HeadsOptions::FIERY}) {
    SCOPED_TRACE(HeadsOptions::Kind_Name(kind));
    HeadsOptions options;
    options.set_kind(kind);
    options.set_in_channels(kChannels);
    options.set_hidden(kChannels);
    auto [cpu, cuda] = CpuAndCuda<model::BevHeads>([&] { return model::BevHeads(options); }, 15);
    torch::manual_seed(16);
    const torch::Tensor states = torch::randn({1, kFuture + 1, kChannels, kCells, kCells});
    torch::NoGradGuard no_grad;
    const model::BevHeadOutputs expected = cpu->forward(states);
    const model::BevHeadOutputs got = cuda->forward(Cuda(states));
    ExpectMatches(expected.segmentation, got.segmentation, "segmentation");
    ExpectMatches(expected.centerness, got.centerness, "centerness");
    ExpectMatches(expected.offset, got.offset, "offset");
    ExpectMatches(expected.flow, got.flow, "flow");
  }
}

}  // namespace
}  // namespace tbp
