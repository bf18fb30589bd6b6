// PoseSync encoder layers (docs/model.md) against hand-worked cases.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "model/posesync/bev_self_attention.h"
#include "model/posesync/posesync_encoder.h"
#include "model/posesync/spatial_cross_attention.h"
#include "stages/posesync/posesync_node.h"

namespace tbp::stages {
namespace {

// A layer config without dropout (the tests compare exact values).
model::DeformableAttentionConfig Config(int64_t dims, int64_t heads, int64_t levels, int64_t points) {
  model::DeformableAttentionConfig c;
  c.embed_dims = dims;
  c.heads = heads;
  c.levels = levels;
  c.points = points;
  c.dropout = 0;
  return c;
}

void SetIdentity(torch::nn::Linear& lin) {
  torch::NoGradGuard g;
  lin->weight.copy_(torch::eye(lin->weight.size(0)));
  lin->bias.zero_();
}

TEST(HeadDirectionGrid, HandValues) {
  const torch::Tensor g = model::HeadDirectionGrid(4, 1, 2);  // [4, 1, 2, 2]
  const float expected[4][2] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
  for (int h = 0; h < 4; ++h) {
    for (int p = 0; p < 2; ++p) {
      EXPECT_NEAR(g[h][0][p][0].item<float>(), expected[h][0] * (p + 1), 1e-6);
      EXPECT_NEAR(g[h][0][p][1].item<float>(), expected[h][1] * (p + 1), 1e-6);
    }
  }
  // 8 heads: the diagonal head is scaled so its larger component is 1.
  EXPECT_NEAR(model::HeadDirectionGrid(8, 1, 1)[1][0][0][0].item<float>(), 1.0, 1e-6);
  EXPECT_NEAR(model::HeadDirectionGrid(8, 1, 1)[1][0][0][1].item<float>(), 1.0, 1e-6);
}

// Two cameras whose features are constant vectors v0, v1; identity projections, zero offsets:
// a query seen by camera 0 only gets v0, by both (v0 + v1) / 2, by none nothing (residual only).
TEST(SpatialCrossAttention, MeanOverTheCamerasThatSeeThePillar) {
  model::DeformableAttentionConfig c = Config(/*dims=*/4, /*heads=*/1, /*levels=*/1, /*points=*/2);
  model::SpatialCrossAttention sca(c, /*anchors=*/2);
  SetIdentity(sca->value_proj);
  SetIdentity(sca->output_proj);
  {
    torch::NoGradGuard g;
    sca->sampling_offsets->bias.zero_();
  }
  sca->eval();
  const torch::Tensor v0 = torch::tensor({1.f, 2.f, 3.f, 4.f}), v1 = torch::tensor({10.f, 20.f, 30.f, 40.f});
  // value [B=1, N=2, 4x4 pixels, C]
  const torch::Tensor value = torch::stack({v0.expand({16, 4}), v1.expand({16, 4})}).unsqueeze(0);
  const torch::Tensor query = torch::randn({1, 3, 4});
  // Both anchors of every query at the image centre.
  const torch::Tensor ref = torch::full({1, 2, 3, 2, 2}, 0.5f);
  torch::Tensor mask = torch::zeros({1, 2, 3, 2}, torch::kBool);
  mask[0][0][0][1] = true;  // query 0: camera 0 (one anchor is enough)
  mask[0][0][1][0] = true;  // query 1: both cameras
  mask[0][1][1][1] = true;
  // query 2: nobody
  const torch::Tensor out = sca->forward(query, value, {{4, 4}}, ref, mask);
  EXPECT_TRUE(torch::allclose(out[0][0], query[0][0] + v0, 1e-5, 1e-5)) << out[0][0];
  EXPECT_TRUE(torch::allclose(out[0][1], query[0][1] + (v0 + v1) / 2, 1e-5, 1e-5)) << out[0][1];
  EXPECT_TRUE(torch::allclose(out[0][2], query[0][2], 1e-6, 1e-6)) << out[0][2];
}

// Anchor k of the pillar feeds points g * D + k: with the attention forced onto point 1 (anchor 1)
// the sample comes from where anchor 1 projects, not anchor 0.
TEST(SpatialCrossAttention, PointsUseTheirOwnAnchor) {
  model::DeformableAttentionConfig c = Config(/*dims=*/2, /*heads=*/1, /*levels=*/1, /*points=*/2);
  model::SpatialCrossAttention sca(c, 2);
  SetIdentity(sca->value_proj);
  SetIdentity(sca->output_proj);
  {
    torch::NoGradGuard g;
    sca->sampling_offsets->bias.zero_();
    sca->attention_weights->bias.copy_(torch::tensor({-1e4f, 0.f}));  // all weight on point 1
  }
  // 1 x 2 image: left pixel (1, 0), right pixel (0, 1).
  const torch::Tensor value = torch::tensor({{1.f, 0.f}, {0.f, 1.f}}).view({1, 1, 2, 2});
  torch::Tensor ref = torch::empty({1, 1, 1, 2, 2});
  ref[0][0][0][0] = torch::tensor({0.25f, 0.5f});  // anchor 0: left pixel centre
  ref[0][0][0][1] = torch::tensor({0.75f, 0.5f});  // anchor 1: right pixel centre
  const torch::Tensor mask = torch::ones({1, 1, 1, 2}, torch::kBool);
  const torch::Tensor q = torch::zeros({1, 1, 2});
  const torch::Tensor out = sca->forward(q, value, {{1, 2}}, ref, mask);
  EXPECT_TRUE(torch::allclose(out[0][0], torch::tensor({0.f, 1.f}), 1e-5, 1e-5)) << out;
}

// offset_init_pixels scales BEVFormer's initial offsets (head direction x (p + 1) pixels).
TEST(SpatialCrossAttention, OffsetInitPixelsScalesTheHeadDirectionGrid) {
  model::DeformableAttentionConfig c = Config(/*dims=*/8, /*heads=*/4, /*levels=*/2, /*points=*/4);
  model::SpatialCrossAttention bevformer(c, 4);
  c.offset_init_pixels = 0.25;
  model::SpatialCrossAttention small(c, 4);
  const torch::Tensor grid = model::HeadDirectionGrid(4, 2, 4).flatten();
  EXPECT_TRUE(torch::allclose(bevformer->sampling_offsets->bias, grid));
  EXPECT_TRUE(torch::allclose(small->sampling_offsets->bias, grid * 0.25));
  // Head 0 (angle 0), level 0, point 3: 4 pixels to the right in BEVFormer's init, 1 here.
  EXPECT_FLOAT_EQ(small->sampling_offsets->bias.view({4, 2, 4, 2})[0][0][3][0].item<float>(), 1.0f);
}

// The node's options reach the layer's config; a negative spread is refused by name.
TEST(SpatialCrossAttention, OffsetInitPixelsComesFromPoseSyncOptions) {
  PoseSyncOptions o;
  o.mutable_grid()->set_x_min(-2);
  o.mutable_grid()->set_x_max(2);
  o.mutable_grid()->set_y_min(-2);
  o.mutable_grid()->set_y_max(2);
  o.mutable_grid()->set_resolution(1);
  StatusOr<model::PoseSyncEncoderConfig> c = EncoderConfigFromOptions(o);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_DOUBLE_EQ(c->cross.offset_init_pixels, 1.0);
  o.set_cross_offset_init_pixels(0.25);
  c = EncoderConfigFromOptions(o);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_DOUBLE_EQ(c->cross.offset_init_pixels, 0.25);
  o.set_cross_offset_init_pixels(-1);
  c = EncoderConfigFromOptions(o);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("PoseSyncOptions.cross_offset_init_pixels must be >= 0, got -1"),
            std::string::npos)
      << c.status().message();
}

// Sampling only the queries a camera sees (the layer's rebatching) must give what sampling
// every query and masking the missed ones gives: the dense form, written out here with the
// kernel called once per camera on all queries. Random weights, two samples with different
// hit patterns (one camera sees nothing in sample 1), values and gradients compared.
TEST(SpatialCrossAttention, RebatchingEqualsDenseMaskedSampling) {
  torch::manual_seed(3);
  model::DeformableAttentionConfig c = Config(/*dims=*/8, /*heads=*/2, /*levels=*/2, /*points=*/4);
  model::SpatialCrossAttention sca(c, /*anchors=*/2);
  {
    torch::NoGradGuard g;
    sca->sampling_offsets->weight.normal_(0, 0.1);
    sca->attention_weights->weight.normal_();
  }
  const int64_t b = 2, n = 3, q = 20, d = 2;
  const model::SpatialShapes shapes = {{4, 6}, {2, 3}};
  const torch::Tensor value = torch::randn({b, n, 24 + 6, 8}, torch::requires_grad());
  const torch::Tensor query = torch::randn({b, q, 8}, torch::requires_grad());
  const torch::Tensor ref = torch::rand({b, n, q, d, 2});
  torch::Tensor mask = torch::rand({b, n, q, d}) < 0.3;
  mask[1][2].fill_(false);

  const torch::Tensor out = sca->forward(query, value, shapes, ref, mask);

  const torch::Tensor level_wh = torch::tensor({6.f, 4.f, 3.f, 2.f}).view({1, 1, 1, 2, 1, 1, 2});
  const torch::Tensor offsets = sca->sampling_offsets(query).view({b, q, 2, 2, 2, d, 2}) / level_wh;
  const torch::Tensor weights =
      torch::softmax(sca->attention_weights(query).view({b, q, 2, 8}), -1).view({b, q, 2, 2, 4});
  const torch::Tensor values = sca->value_proj(value).view({b, n, 30, 2, 4});
  const torch::Tensor hit = mask.any(-1).to(torch::kFloat);
  torch::Tensor slots = torch::zeros({b, q, 8});
  for (int64_t cam = 0; cam < n; ++cam) {
    const torch::Tensor loc = (ref.select(1, cam).view({b, q, 1, 1, 1, d, 2}) + offsets).view({b, q, 2, 2, 4, 2});
    slots =
        slots + model::MsDeformAttn(values.select(1, cam), shapes, {}, loc, weights) * hit.select(1, cam).unsqueeze(-1);
  }
  const torch::Tensor dense = query + sca->output_proj(slots / hit.sum(1).clamp_min(1.0).unsqueeze(-1));
  ASSERT_TRUE(torch::allclose(out, dense, 1e-5, 1e-6)) << (out - dense).abs().max();

  const torch::Tensor probe = torch::randn_like(out);
  const auto grads = torch::autograd::grad({(out * probe).sum()}, {query, value, sca->sampling_offsets->weight});
  const auto dense_grads =
      torch::autograd::grad({(dense * probe).sum()}, {query, value, sca->sampling_offsets->weight});
  for (size_t i = 0; i < grads.size(); ++i) {
    EXPECT_TRUE(torch::allclose(grads[i], dense_grads[i], 1e-4, 1e-5))
        << i << ": " << (grads[i] - dense_grads[i]).abs().max();
  }
}

// With zero offsets every point samples the query's own cell centre, so the static self-
// attention is q + output_proj(value_proj(q)) exactly.
TEST(BevSelfAttention, ZeroOffsetsSampleTheQueryItself) {
  model::DeformableAttentionConfig c = Config(/*dims=*/8, /*heads=*/2, /*levels=*/1, /*points=*/4);
  model::BevSelfAttention sa(c);
  {
    torch::NoGradGuard g;
    sa->sampling_offsets->bias.zero_();
    sa->attention_weights->weight.normal_();  // weights vary, the sample does not
  }
  sa->eval();
  const int64_t rows = 3, cols = 5;
  const torch::Tensor q = torch::randn({2, rows * cols, 8}), pos = torch::randn({2, rows * cols, 8});
  const torch::Tensor expected = q + sa->output_proj(sa->value_proj(q));
  EXPECT_TRUE(torch::allclose(sa->forward(q, pos, rows, cols), expected, 1e-5, 1e-5));
}

TEST(BevSelfAttention, ReferencePointsAreCellCentres) {
  const torch::Tensor r = model::BevReferencePoints(2, 4, torch::kFloat);  // q = i * 4 + j
  EXPECT_FLOAT_EQ(r[0][0].item<float>(), 0.125f);                          // u = (j + 0.5) / cols
  EXPECT_FLOAT_EQ(r[0][1].item<float>(), 0.25f);                           // v = (i + 0.5) / rows
  EXPECT_FLOAT_EQ(r[6][0].item<float>(), 0.625f);                          // i = 1, j = 2
  EXPECT_FLOAT_EQ(r[6][1].item<float>(), 0.75f);
}

model::PoseSyncEncoderConfig TinyConfig() {
  model::PoseSyncEncoderConfig c;
  c.rows = 6;
  c.cols = 7;
  c.cameras = 3;
  c.anchors = 4;
  c.layers = 2;
  c.ffn_dims = 16;
  c.cross.embed_dims = 8;
  c.cross.heads = 2;
  c.cross.levels = 2;
  c.cross.points = 4;
  c.cross.dropout = 0;
  return c;
}

struct Inputs {
  std::vector<torch::Tensor> feats;
  torch::Tensor ref, mask;
};

Inputs RandomInputs(const model::PoseSyncEncoderConfig& c, int64_t b) {
  Inputs in;
  in.feats = {torch::randn({b, c.cameras, c.cross.embed_dims, 4, 6}),
              torch::randn({b, c.cameras, c.cross.embed_dims, 2, 3})};
  const int64_t q = c.rows * c.cols;
  in.ref = torch::rand({b, c.cameras, q, c.anchors, 2});
  in.mask = torch::rand({b, c.cameras, q, c.anchors}) > 0.5;
  return in;
}

TEST(PoseSyncEncoder, ShapesAndFramesAreIndependentBatchEntries) {
  torch::manual_seed(0);
  model::PoseSyncEncoder encoder(TinyConfig());
  encoder->eval();
  const Inputs in = RandomInputs(TinyConfig(), 2);
  const torch::Tensor both = encoder->forward(in.feats, in.ref, in.mask);
  ASSERT_EQ(both.sizes(), torch::IntArrayRef({2, 8, 6, 7}));
  for (int64_t f = 0; f < 2; ++f) {
    const torch::Tensor one = encoder->forward({in.feats[0].narrow(0, f, 1), in.feats[1].narrow(0, f, 1)},
                                               in.ref.narrow(0, f, 1), in.mask.narrow(0, f, 1));
    EXPECT_TRUE(torch::allclose(one[0], both[f], 1e-5, 1e-5)) << "frame " << f;
  }
}

TEST(PoseSyncEncoder, QueryLayoutIsRowMajorOverTheGrid) {
  // A camera that sees only cell (i=2, j=5): only that cell differs from the no-camera output.
  torch::manual_seed(1);
  model::PoseSyncEncoderConfig c = TinyConfig();
  c.layers = 1;
  c.self_attention = false;
  model::PoseSyncEncoder encoder(c);
  encoder->eval();
  Inputs in = RandomInputs(c, 1);
  in.mask.zero_();
  const torch::Tensor blind = encoder->forward(in.feats, in.ref, in.mask);
  in.mask[0][1][2 * c.cols + 5] = true;
  const torch::Tensor seeing = encoder->forward(in.feats, in.ref, in.mask);
  const torch::Tensor changed = (blind - seeing).abs().sum(1)[0] > 1e-6;  // [X, Y]
  EXPECT_EQ(changed.sum().item<int64_t>(), 1);
  EXPECT_TRUE(changed[2][5].item<bool>());
}

TEST(PoseSyncEncoder, GradientsReachQueriesEmbeddingsAndOffsets) {
  torch::manual_seed(2);
  model::PoseSyncEncoder encoder(TinyConfig());
  const Inputs in = RandomInputs(TinyConfig(), 1);
  in.mask.fill_(true);
  {
    // At BEVFormer's init the offset and weight Linears are zero, so nothing flows back to the
    // position tables yet; one training step later it does. Move them off zero first.
    torch::NoGradGuard g;
    for (auto& item : encoder->named_parameters()) {
      if (item.key().find("self_attn.attention_weights.weight") != std::string::npos) item.value().normal_(0, 0.1);
    }
  }
  encoder->forward(in.feats, in.ref, in.mask).pow(2).sum().backward();
  for (const auto& name : {"bev_queries.weight", "row_embed.weight", "cams_embeds", "level_embeds",
                           "layers.0.cross_attn.sampling_offsets.weight", "layers.0.self_attn.value_proj.weight",
                           "layers.1.ffn.0.weight"}) {
    const torch::Tensor g = encoder->named_parameters()[name].grad();
    ASSERT_TRUE(g.defined()) << name;
    EXPECT_GT(g.abs().sum().item<double>(), 0) << name;
  }
}

}  // namespace
}  // namespace tbp::stages
