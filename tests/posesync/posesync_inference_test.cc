// PoseSyncInference (the encoder's eval-mode path) against the encoder module's own forward:
// paper widths at a reduced, non-square grid, the tiny widths, no self-attention, a batch of
// two, chunk sizes that do not divide the grid, and two threads calling at once.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <thread>

#include "model/posesync/posesync_encoder.h"

namespace tbp::model {
namespace {

struct Inputs {
  std::vector<torch::Tensor> feats;
  torch::Tensor ref, mask;
};

// Feature maps of every level, locations reaching past the image, and hit masks where a query is
// seen by no camera, by one, or by several (some anchors of a hit query invalid).
Inputs MakeInputs(const PoseSyncEncoderConfig& c, int64_t batch, const SpatialShapes& shapes, uint64_t seed) {
  torch::manual_seed(seed);
  Inputs in;
  for (const auto& [h, w] : shapes) in.feats.push_back(torch::randn({batch, c.cameras, c.cross.embed_dims, h, w}));
  const int64_t q = c.rows * c.cols;
  in.ref = torch::rand({batch, c.cameras, q, c.anchors, 2}) * 1.4 - 0.2;
  in.mask = (torch::rand({batch, c.cameras, q, c.anchors}) < 0.3) &
            (torch::rand({batch, c.cameras, q, 1}) < 0.4).expand({batch, c.cameras, q, c.anchors});
  return in;
}

// The module with every parameter moved off its initial value (offsets and attention weights
// start at zero, which would hide mistakes in how they are read).
PoseSyncEncoder MakeEncoder(const PoseSyncEncoderConfig& c, uint64_t seed) {
  torch::manual_seed(seed);
  PoseSyncEncoder encoder(c);
  torch::NoGradGuard no_grad;
  for (auto& p : encoder->parameters()) p.add_(torch::randn_like(p) * 0.05);
  encoder->eval();
  return encoder;
}

PoseSyncEncoderConfig PaperWidths(int64_t rows, int64_t cols) {
  PoseSyncEncoderConfig c;  // the defaults are the paper's: C 256, 8 heads, 4 levels, 8 points, 6 layers
  c.rows = rows;
  c.cols = cols;
  c.cross.dropout = 0.1;  // eval mode: identity in both paths
  return c;
}

// PoseSyncInference itself and the module's own forward on the same inputs, in eval mode
// without autograd.
std::pair<torch::Tensor, torch::Tensor> BothPaths(PoseSyncEncoder& encoder, const Inputs& in) {
  torch::NoGradGuard no_grad;
  const torch::Tensor fused =
      PoseSyncInference(*encoder, encoder->config().inference_chunk).Forward(in.feats, in.ref, in.mask);
  encoder->set_fused_inference(false);
  const torch::Tensor reference = encoder->forward(in.feats, in.ref, in.mask);
  encoder->set_fused_inference(true);
  return {fused, reference};
}

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a - b).abs().max().item<double>();
}

const SpatialShapes kPaperLevels = {{7, 15}, {4, 8}, {2, 4}, {1, 2}};

TEST(PoseSyncInference, PaperWidthsEqualTheModule) {
  PoseSyncEncoderConfig c = PaperWidths(12, 17);
  c.inference_chunk = 50;  // 204 queries: four full chunks and a tail
  PoseSyncEncoder encoder = MakeEncoder(c, 1);
  const Inputs in = MakeInputs(c, 1, kPaperLevels, 2);
  const auto [fused, reference] = BothPaths(encoder, in);
  EXPECT_EQ(fused.sizes(), torch::IntArrayRef({1, 256, 12, 17}));
  EXPECT_GT(reference.abs().max().item<double>(), 1.0);
  EXPECT_LT(MaxAbsDiff(fused, reference), 5e-5);
}

// The module as the reference above samples through the same fused kernel as the inference
// path (kernels::DeformableSample). Here the reference samples with LibTorch's grid_sample
// instead (MsDeformAttnImpl::kReference, itself checked against a hand-computed bilinear case in
// tests/attention), so a mistake in the shared sampler cannot pass both sides.
TEST(PoseSyncInference, PaperWidthsEqualTheModuleSamplingThroughGridSample) {
  PoseSyncEncoderConfig c = PaperWidths(6, 7);
  c.layers = 2;
  PoseSyncEncoder encoder = MakeEncoder(c, 12);
  PoseSyncEncoderConfig grid_sample = c;
  grid_sample.cross.kernel.impl = MsDeformAttnImpl::kReference;
  PoseSyncEncoder reference(grid_sample);
  {
    torch::NoGradGuard no_grad;
    const auto source = encoder->named_parameters();
    for (auto& p : reference->named_parameters()) p.value().copy_(source[p.key()]);
  }
  reference->eval();
  const Inputs in = MakeInputs(c, 1, kPaperLevels, 13);
  torch::NoGradGuard no_grad;
  const torch::Tensor fused = encoder->forward(in.feats, in.ref, in.mask);
  const torch::Tensor sampled = reference->forward(in.feats, in.ref, in.mask);
  EXPECT_GT(sampled.abs().max().item<double>(), 1.0);
  EXPECT_LT(MaxAbsDiff(fused, sampled), 5e-5);
}

TEST(PoseSyncInference, TinyWidthsBatchOfTwoAndOneQueryPerChunk) {
  PoseSyncEncoderConfig c;
  c.rows = 9;
  c.cols = 6;
  c.cameras = 3;
  c.layers = 2;
  c.ffn_dims = 64;
  c.cross.embed_dims = 32;
  c.cross.heads = 4;
  c.cross.levels = 2;
  c.cross.points = 4;
  c.cross.dropout = 0;
  for (const int64_t chunk : {1, 7, 1000}) {
    c.inference_chunk = chunk;
    PoseSyncEncoder encoder = MakeEncoder(c, 3);
    const Inputs in = MakeInputs(c, 2, {{4, 8}, {2, 4}}, 4);
    const auto [fused, reference] = BothPaths(encoder, in);
    EXPECT_LT(MaxAbsDiff(fused, reference), 2e-5) << "chunk " << chunk;
    EXPECT_GT(MaxAbsDiff(fused[0], fused[1]), 1e-2) << "the two samples differ";
  }
}

TEST(PoseSyncInference, WithoutSelfAttention) {
  PoseSyncEncoderConfig c = PaperWidths(5, 8);
  c.self_attention = false;
  c.layers = 2;
  PoseSyncEncoder encoder = MakeEncoder(c, 5);
  const Inputs in = MakeInputs(c, 1, kPaperLevels, 6);
  const auto [fused, reference] = BothPaths(encoder, in);
  EXPECT_LT(MaxAbsDiff(fused, reference), 5e-5);
}

TEST(PoseSyncInference, TwoThreadsAtOnceGetTheirOwnResults) {
  PoseSyncEncoderConfig c = PaperWidths(6, 6);
  c.layers = 2;
  PoseSyncEncoder encoder = MakeEncoder(c, 7);
  const Inputs a = MakeInputs(c, 1, kPaperLevels, 8), b = MakeInputs(c, 1, kPaperLevels, 9);
  torch::Tensor alone_a, alone_b, together_a, together_b;
  {
    torch::NoGradGuard no_grad;
    alone_a = encoder->forward(a.feats, a.ref, a.mask);
    alone_b = encoder->forward(b.feats, b.ref, b.mask);
  }
  auto run = [&](const Inputs& in, torch::Tensor* out) {
    torch::NoGradGuard no_grad;  // thread-local
    for (int i = 0; i < 3; ++i) *out = encoder->forward(in.feats, in.ref, in.mask);
  };
  std::thread ta(run, std::cref(a), &together_a), tb(run, std::cref(b), &together_b);
  ta.join();
  tb.join();
  EXPECT_TRUE(torch::equal(alone_a, together_a));
  EXPECT_TRUE(torch::equal(alone_b, together_b));
}

// forward() takes the fused path exactly in eval mode without autograd (and with it on): its
// output is then PoseSyncInference's bit for bit, and otherwise the module's.
TEST(PoseSyncInference, ForwardDispatchesOnlyInEvalModeWithoutAutograd) {
  PoseSyncEncoderConfig c = PaperWidths(4, 5);
  c.layers = 1;
  c.cross.dropout = 0;  // train mode below must be deterministic
  PoseSyncEncoder encoder = MakeEncoder(c, 10);
  const Inputs in = MakeInputs(c, 1, kPaperLevels, 11);
  torch::Tensor fused, module;
  {
    torch::NoGradGuard no_grad;
    fused = PoseSyncInference(*encoder, c.inference_chunk).Forward(in.feats, in.ref, in.mask);
    encoder->set_fused_inference(false);
    module = encoder->forward(in.feats, in.ref, in.mask);
    encoder->set_fused_inference(true);
    ASSERT_FALSE(torch::equal(fused, module)) << "the two paths round differently; the test needs that";
    EXPECT_TRUE(torch::equal(encoder->forward(in.feats, in.ref, in.mask), fused));
    encoder->train();
    EXPECT_TRUE(torch::equal(encoder->forward(in.feats, in.ref, in.mask), module));
    encoder->eval();
  }
  // Autograd on (eval mode): the module, whose output has a graph to differentiate.
  const torch::Tensor with_grad = encoder->forward(in.feats, in.ref, in.mask);
  EXPECT_TRUE(with_grad.requires_grad());
  EXPECT_TRUE(torch::equal(with_grad.detach(), module));
}

}  // namespace
}  // namespace tbp::model
