// StptModel (plugins/temporal_stpt/stpt.h): option defaults, level sizes, output shapes on the
// tiny grid and on odd grids for the SLQ / SPE ablation switches, the map prior's effect,
// gradients to every parameter.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <functional>
#include <utility>

#include "plugins/temporal_stpt/stpt.h"

namespace tbp::plugins::stpt {
namespace {

model::TemporalShape Shape(int64_t c, int64_t rows, int64_t cols) {
  model::TemporalShape s;
  s.bev_channels = c;
  s.map_channels = c;
  s.state_channels = c;
  s.past_frames = 3;
  s.future_frames = 4;
  s.rows = rows;
  s.cols = cols;
  return s;
}

StptConfig Config(const model::TemporalShape& shape, bool slq, bool spe, double drop_path = 0.0) {
  StptOptions o;
  o.set_separate_queries(slq);
  o.set_map_prior(spe);
  o.set_drop_path(static_cast<float>(drop_path));
  StatusOr<StptConfig> c = StptConfigFromOptions(o, shape);
  EXPECT_TRUE(c.ok()) << c.status().message();
  return *c;
}

// Options of a decoder without blocks (every decoder depth 0), no map prior, no drop path: the
// decoder is then only the skips, the time vectors and the upsampling (d2, d3).
StptOptions BlocklessDecoderOptions() {
  StptOptions o;
  o.set_map_prior(false);
  o.set_drop_path(0);
  for (int l = 0; l < 4; ++l) o.add_decoder_depths(0);
  return o;
}

// The model of a config, seeded 0, in eval mode, with its queries zeroed (d2, d3).
StptModel ZeroQueryModel(const StptConfig& config) {
  torch::manual_seed(0);
  StptModel model(config);
  model->eval();
  torch::NoGradGuard no_grad;
  model->queries.zero_();
  return model;
}

// What such a model computes for one time, by hand from its own stem, encoder, downsampling,
// upsampling and output modules, with zero queries: z = skip(3, m3), then for l = 2, 1, 0
// z = crop(upsample(z)) + skip(l, m_l); the state is head(norm_out(z)). bev [B, 3, C, X, Y];
// skip(l, m_l) is what level l adds, from its encoder feature m_l [B, h, w, D_l] (the plain
// U-Net adds m_l itself).
using SkipTerm = std::function<torch::Tensor(int, const torch::Tensor&)>;
torch::Tensor HandUNet(StptModel& model, const torch::Tensor& bev, const SkipTerm& skip) {
  const int64_t B = bev.size(0);
  std::vector<torch::Tensor> memory;  // [B, h, w, D] per level
  torch::Tensor x = model->stem->forward(bev.reshape({B, bev.size(1) * bev.size(2), bev.size(3), bev.size(4)}));
  for (int l = 0; l < 4; ++l) {
    if (l > 0) x = model->downsample->at<torch::nn::Conv2dImpl>(l - 1).forward(x);
    memory.push_back(model->encoder->at<SwinStageImpl>(l).forward(x.permute({0, 2, 3, 1})));
    x = memory.back().permute({0, 3, 1, 2});
  }
  torch::Tensor z = skip(3, memory[3]);
  for (int l = 3; l > 0; --l) {
    const torch::Tensor up =
        model->upsample->at<torch::nn::ConvTranspose2dImpl>(l - 1).forward(z.permute({0, 3, 1, 2}));
    z = up.narrow(2, 0, memory[l - 1].size(1)).narrow(3, 0, memory[l - 1].size(2)).permute({0, 2, 3, 1}) +
        skip(l - 1, memory[l - 1]);
  }
  return model->head(model->norm_out(z).permute({0, 3, 1, 2}));  // [B, C_state, X, Y]
}

// The plain U-Net's skip: each level adds its encoder feature.
torch::Tensor PlainSkip(int, const torch::Tensor& m) { return m; }

// Two models of configs `a` and `b` built from the same seed, in eval mode: an option that
// starts as a no-op must leave the untrained model's outputs as they were.
std::pair<StptModel, StptModel> SameSeedModels(const StptConfig& a, const StptConfig& b, uint64_t seed) {
  torch::manual_seed(seed);
  StptModel first(a);
  torch::manual_seed(seed);
  StptModel second(b);
  first->eval();
  second->eval();
  return {first, second};
}

TEST(StptConfig, DefaultsDeriveFromTheShape) {
  StatusOr<StptConfig> c = StptConfigFromOptions(StptOptions(), Shape(32, 50, 50));
  ASSERT_TRUE(c.ok()) << c.status().message();
  // C_state 32 gives the tiny config of docs/model.md.
  EXPECT_EQ(c->dims, (std::vector<int64_t>{32, 32, 64, 64}));
  EXPECT_EQ(c->heads, (std::vector<int64_t>{2, 2, 4, 4}));
  EXPECT_EQ(c->encoder_depths, (std::vector<int64_t>{2, 2, 2, 2}));
  EXPECT_EQ(c->decoder_depths, (std::vector<int64_t>{2, 2, 2, 2}));
  EXPECT_EQ(c->window, 4);
  EXPECT_DOUBLE_EQ(c->mlp_ratio, 4.0);
  EXPECT_NEAR(c->drop_path, 0.1, 1e-7);
  EXPECT_TRUE(c->separate_queries);
  EXPECT_TRUE(c->map_prior);
  // Narrow states: one head per level.
  EXPECT_EQ(StptConfigFromOptions(StptOptions(), Shape(8, 10, 13))->heads, (std::vector<int64_t>{1, 1, 1, 1}));
}

TEST(StptConfig, RejectsInconsistentOptions) {
  StptOptions o;
  for (int d : {64, 128, 256, 512}) o.add_dims(d);
  for (int h : {2, 4, 8}) o.add_heads(h);  // one short
  EXPECT_FALSE(StptConfigFromOptions(o, Shape(64, 200, 200)).ok());
  o.add_heads(16);
  EXPECT_TRUE(StptConfigFromOptions(o, Shape(64, 200, 200)).ok());  // the paper config
  o.set_heads(1, 3);                                                // 128 % 3 != 0
  EXPECT_FALSE(StptConfigFromOptions(o, Shape(64, 200, 200)).ok());
}

TEST(StptLevelSizes, CeilHalving) {
  EXPECT_EQ(StptLevelSizes(50, 4), (std::vector<int64_t>{50, 25, 13, 7}));
  EXPECT_EQ(StptLevelSizes(200, 4), (std::vector<int64_t>{200, 100, 50, 25}));
  EXPECT_EQ(StptLevelSizes(13, 4), (std::vector<int64_t>{13, 7, 4, 2}));
  EXPECT_EQ(StptLevelSizes(10, 4), (std::vector<int64_t>{10, 5, 3, 2}));
}

TEST(SinusoidalTimeEncoding, ByHand) {
  const torch::Tensor pe = SinusoidalTimeEncoding(3, 4);
  // pe[t, 2k] = sin(t w_k), pe[t, 2k+1] = cos(t w_k), w_k = 10000^(-2k/4): w_0 = 1, w_1 = 0.01.
  const torch::Tensor expected = torch::tensor({0.f, 1.f, 0.f, 1.f,                                            //
                                                std::sin(1.f), std::cos(1.f), std::sin(.01f), std::cos(.01f),  //
                                                std::sin(2.f), std::cos(2.f), std::sin(.02f), std::cos(.02f)})
                                     .view({3, 4});
  EXPECT_TRUE(torch::allclose(pe, expected, 1e-6, 1e-6)) << pe;
}

// (c) Tiny config on 50x50: [B, T'+1, C_state, X, Y].
TEST(StptModel, TinyShape) {
  torch::manual_seed(0);
  const model::TemporalShape shape = Shape(32, 50, 50);
  StptModel model(Config(shape, true, true, 0.1));
  model->eval();
  EXPECT_EQ(model->queries.sizes(), torch::IntArrayRef({5, 64, 7, 7}));
  torch::NoGradGuard no_grad;
  const torch::Tensor out = model->forward(torch::randn({1, 3, 32, 50, 50}), torch::randn({1, 32, 50, 50}));
  EXPECT_EQ(out.sizes(), torch::IntArrayRef({1, 5, 32, 50, 50}));
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
}

// (c) An odd grid (13x10: 13 -> 7 -> 4 -> 2, 10 -> 5 -> 3 -> 2) for every SLQ / SPE setting.
TEST(StptModel, OddGridShapesForEveryAblation) {
  const model::TemporalShape shape = Shape(8, 13, 10);
  for (bool slq : {true, false}) {
    for (bool spe : {true, false}) {
      torch::manual_seed(0);
      StptModel model(Config(shape, slq, spe));
      model->eval();
      EXPECT_EQ(model->queries.size(0), slq ? 5 : 1);
      EXPECT_EQ(model->time_encoding.defined(), !slq);
      EXPECT_EQ(model->has_map_prior(), spe);
      torch::NoGradGuard no_grad;
      const torch::Tensor out = model->forward(torch::randn({2, 3, 8, 13, 10}), torch::randn({2, 8, 13, 10}));
      EXPECT_EQ(out.sizes(), torch::IntArrayRef({2, 5, 8, 13, 10})) << "slq " << slq << " spe " << spe;
      EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
      if (slq) {
        // Separate queries start at zero (decoder_skip), so the times start equal and
        // separate only as the queries learn; random queries stand in for learned ones.
        EXPECT_EQ(model->queries.abs().max().item<float>(), 0.f);
        EXPECT_LT((out.select(1, 0) - out.select(1, 4)).abs().max().item<float>(), 1e-4);
        model->queries.normal_();
      }
      // The times are distinct states (separate queries, or the time encoding).
      const torch::Tensor distinct = model->forward(torch::randn({2, 3, 8, 13, 10}), torch::randn({2, 8, 13, 10}));
      EXPECT_GT((distinct.select(1, 0) - distinct.select(1, 4)).abs().max().item<float>(), 1e-2)
          << "slq " << slq << " spe " << spe;
    }
  }
}

// (d) SPE off ignores map_feat; SPE on depends on it (and requires it).
TEST(StptModel, MapPriorSwitch) {
  const model::TemporalShape shape = Shape(8, 12, 12);
  const torch::Tensor bev = torch::randn({1, 3, 8, 12, 12});
  const torch::Tensor map_a = torch::randn({1, 8, 12, 12}), map_b = torch::randn({1, 8, 12, 12});
  torch::NoGradGuard no_grad;
  {
    torch::manual_seed(0);
    StptModel off(Config(shape, true, false));
    off->eval();
    for (const auto& p : off->named_parameters()) EXPECT_EQ(p.key().find("map_prior"), std::string::npos) << p.key();
    const torch::Tensor a = off->forward(bev, map_a);
    EXPECT_TRUE(torch::equal(a, off->forward(bev, map_b)));
    EXPECT_TRUE(torch::equal(a, off->forward(bev, torch::Tensor())));
  }
  {
    torch::manual_seed(0);
    StptModel on(Config(shape, true, true));
    on->eval();
    EXPECT_FALSE(torch::allclose(on->forward(bev, map_a), on->forward(bev, map_b)));
    EXPECT_THROW(on->forward(bev, torch::Tensor()), c10::Error);
  }
  {
    // No map channels in the shape: no prior whatever the option says.
    model::TemporalShape no_map = shape;
    no_map.map_channels = 0;
    StptModel none(Config(no_map, true, true));
    EXPECT_FALSE(none->has_map_prior());
  }
}

// (d2) decoder_skip: with no decoder blocks and zero queries, the decoder is a U-Net over the
// encoder: z = m3, then z = crop(upsample(z)) + m_l for l = 2, 1, 0, and every time's state is
// head(norm_out(z)), computed here from the model's own stem, encoder, downsampling and
// upsampling modules (so a skip missing at any level shows). Without the skip the state is a
// function of the upsampled zero queries only, the same whatever the input (the paper's
// decoder reads the encoder only through cross-attention, and there are no blocks here).
TEST(StptModel, DecoderSkipAddsTheEncoderFeatureAtEveryLevel) {
  const model::TemporalShape shape = Shape(8, 12, 10);
  const torch::Tensor bev_a = torch::randn({2, 3, 8, 12, 10}), bev_b = torch::randn({2, 3, 8, 12, 10});
  torch::NoGradGuard no_grad;
  for (bool skip : {true, false}) {
    StptOptions o = BlocklessDecoderOptions();
    o.set_decoder_skip(skip);
    StatusOr<StptConfig> config = StptConfigFromOptions(o, shape);
    ASSERT_TRUE(config.ok()) << config.status().message();
    EXPECT_EQ(config->decoder_skip, skip);
    StptModel model = ZeroQueryModel(*config);
    const torch::Tensor out = model->forward(bev_a);  // [2, 5, 8, 12, 10]
    if (skip) {
      const torch::Tensor expected = HandUNet(model, bev_a, PlainSkip);
      for (int t = 0; t < 5; ++t) {
        EXPECT_TRUE(torch::allclose(out.select(1, t), expected, 1e-5, 1e-5)) << "t " << t;
      }
    } else {
      EXPECT_TRUE(torch::allclose(out, model->forward(bev_b), 1e-6, 1e-6));
    }
  }
}

// (d3) decoder_time_embedding: the same U-Net as (d2), with each level's per-time vector added
// after the skip: z_t = m3 + e3[t], then z_t = crop(upsample(z_t)) + m_l + e_l[t], and state t =
// head(norm_out(z_t)). Off (the default) there are no such parameters and the times are equal;
// on, the vectors start at zero, so the untrained model is the one without them.
TEST(StptModel, DecoderTimeEmbeddingAddsAPerTimeVectorAtEveryLevel) {
  const model::TemporalShape shape = Shape(8, 12, 10);
  EXPECT_FALSE(StptOptions().decoder_time_embedding());
  const torch::Tensor bev = torch::randn({2, 3, 8, 12, 10});
  torch::NoGradGuard no_grad;
  {
    // Untrained, the option changes nothing: same seed, same outputs (full decoder blocks).
    StptConfig off = Config(shape, true, false), on = off;
    on.decoder_time_embedding = true;
    auto [a, b] = SameSeedModels(off, on, 3);
    EXPECT_TRUE(torch::equal(a->forward(bev), b->forward(bev)));
  }
  for (bool embed : {true, false}) {
    StptOptions o = BlocklessDecoderOptions();
    o.set_decoder_time_embedding(embed);
    StatusOr<StptConfig> config = StptConfigFromOptions(o, shape);
    ASSERT_TRUE(config.ok()) << config.status().message();
    EXPECT_EQ(config->decoder_time_embedding, embed);
    StptModel model = ZeroQueryModel(*config);
    int64_t embeddings = 0;
    for (const auto& p : model->named_parameters()) {
      if (p.key().rfind("decoder_time.", 0) != 0) continue;
      const int64_t l = std::stoll(p.key().substr(13));
      EXPECT_EQ(p.value().sizes(), torch::IntArrayRef({5, config->dims[l]})) << p.key();
      ++embeddings;
    }
    EXPECT_EQ(embeddings, embed ? 4 : 0);
    if (embed) {
      // They start at zero (the untrained model equals the one without them); learned ones differ.
      for (int l = 0; l < 4; ++l) {
        EXPECT_EQ(model->decoder_time->at(l).abs().max().item<float>(), 0.f);
        model->decoder_time->at(l).normal_();
      }
    }
    const torch::Tensor out = model->forward(bev);  // [2, 5, 8, 12, 10]
    if (!embed) {
      for (int t = 1; t < 5; ++t) EXPECT_TRUE(torch::allclose(out.select(1, t), out.select(1, 0), 1e-6, 1e-6));
      continue;
    }
    for (int t = 0; t < 5; ++t) {
      const torch::Tensor expected =
          HandUNet(model, bev, [&](int l, const torch::Tensor& m) { return m + model->decoder_time->at(l)[t]; });
      EXPECT_TRUE(torch::allclose(out.select(1, t), expected, 1e-5, 1e-5)) << "t " << t;
    }
    EXPECT_GT((out.select(1, 4) - out.select(1, 0)).abs().max().item<double>(), 1e-4);
  }
}

// (d4) decoder_skip_motion: each time's skip is its own 3x3 conv of the encoder feature. It starts
// as the identity (the untrained model equals the plain skip's, same draws), needs the skip, and
// a time whose kernels are set to shift by one cell decodes the U-Net of (d2) with every level's
// skip shifted by one cell: z_t = S(m3), then z_t = crop(upsample(z_t)) + S(m_l).
TEST(StptModel, DecoderSkipMotionConvolvesEachTimesSkip) {
  const model::TemporalShape shape = Shape(8, 12, 10);
  EXPECT_FALSE(StptOptions().decoder_skip_motion());
  const torch::Tensor bev = torch::randn({2, 3, 8, 12, 10});
  torch::NoGradGuard no_grad;
  {
    StptConfig plain = Config(shape, true, true), motion = plain;
    motion.decoder_skip_motion = true;
    auto [a, b] = SameSeedModels(plain, motion, 5);
    const torch::Tensor map = torch::randn({2, 8, 12, 10});
    EXPECT_TRUE(torch::allclose(a->forward(bev, map), b->forward(bev, map), 1e-6, 1e-6));
  }
  StptOptions no_skip;
  no_skip.set_decoder_skip(false);
  no_skip.set_decoder_skip_motion(true);
  StatusOr<StptConfig> refused = StptConfigFromOptions(no_skip, shape);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(std::string(refused.status().message()).find("needs decoder_skip: true"), std::string::npos);

  StptOptions o = BlocklessDecoderOptions();
  o.set_decoder_skip_motion(true);
  StatusOr<StptConfig> config = StptConfigFromOptions(o, shape);
  ASSERT_TRUE(config.ok()) << config.status().message();
  StptModel model = ZeroQueryModel(*config);
  ASSERT_EQ(model->skip_motion->size(), 4u);
  // Time 2 of every level reads the cell one row up (its output at row r is the input at r - 1,
  // zero at row 0); the other times keep the identity.
  const int t_shift = 2;
  for (int l = 0; l < 4; ++l) {
    auto& conv = model->skip_motion->at<torch::nn::Conv2dImpl>(l);
    const int64_t d = config->dims[l];
    EXPECT_EQ(conv.weight.sizes(), torch::IntArrayRef({5 * d, d, 3, 3}));
    torch::Tensor w = conv.weight.narrow(0, t_shift * d, d);
    w.zero_();
    w.select(3, 1).select(2, 0).copy_(torch::eye(d));
  }
  const torch::Tensor out = model->forward(bev);  // [2, 5, 8, 12, 10]
  const torch::Tensor identity = HandUNet(model, bev, PlainSkip);
  for (int t = 0; t < 5; ++t) {
    if (t != t_shift) EXPECT_TRUE(torch::allclose(out.select(1, t), identity, 1e-5, 1e-5)) << "t " << t;
  }
  // By hand for the shifted time: every level's feature shifted down one row ([B, h, w, D]).
  const auto shifted = [](int, const torch::Tensor& m) {
    return torch::cat({torch::zeros_like(m.narrow(1, 0, 1)), m.narrow(1, 0, m.size(1) - 1)}, 1);
  };
  const torch::Tensor expected = HandUNet(model, bev, shifted);
  EXPECT_TRUE(torch::allclose(out.select(1, t_shift), expected, 1e-5, 1e-5));
  EXPECT_GT((out.select(1, t_shift) - identity).abs().max().item<double>(), 1e-4);
}

// Stochastic depth rising linearly over the encoder as in Swin, and mirrored over the decoder
// (tbp's choice, stpt.h): the encoder's 8 blocks (finest level first) drop 0 .. 0.1 rising, the
// decoder's 8 blocks in the order they run (coarsest level first) 0.1 .. 0 falling, so the
// coarsest blocks of both drop most.
TEST(StptModel, StochasticDepthRisesOverTheEncoderAndFallsOverTheDecoder) {
  StptModel model(Config(Shape(32, 16, 16), true, true, /*drop_path=*/0.1));
  std::vector<double> encoder, decoder;
  for (size_t l = 0; l < 4; ++l) {
    const auto& blocks = model->encoder->at<SwinStageImpl>(l).blocks;
    for (size_t k = 0; k < blocks->size(); ++k) encoder.push_back(blocks->at<SwinBlockImpl>(k).options().drop_path);
  }
  for (size_t l = 4; l-- > 0;) {
    const auto& blocks = model->decoder->at<SwinStageImpl>(l).blocks;
    for (size_t k = 0; k < blocks->size(); ++k) decoder.push_back(blocks->at<SwinBlockImpl>(k).options().drop_path);
  }
  ASSERT_EQ(encoder.size(), 8u);
  ASSERT_EQ(decoder.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_NEAR(encoder[i], 0.1 * i / 7, 1e-6) << "encoder block " << i;
    EXPECT_NEAR(decoder[i], 0.1 * (7 - i) / 7, 1e-6) << "decoder block " << i << " in running order";
  }
}

// (e) Every parameter gets a non-zero gradient (map prior on), SLQ on (with the per-level time
// vectors) and off.
TEST(StptModel, GradientsReachEveryParameter) {
  const model::TemporalShape shape = Shape(8, 13, 10);
  for (bool slq : {true, false}) {
    torch::manual_seed(0);
    StptConfig config = Config(shape, slq, true);
    config.decoder_time_embedding = slq;  // the per-level time vectors get gradients too
    config.decoder_skip_motion = slq;     // and the per-time skip convolutions
    StptModel model(config);
    model->train();
    const torch::Tensor out = model->forward(torch::randn({2, 3, 8, 13, 10}), torch::randn({2, 8, 13, 10}));
    (out * torch::randn_like(out)).sum().backward();
    int64_t checked = 0;
    for (const auto& p : model->named_parameters()) {
      ++checked;
      const torch::Tensor g = p.value().grad();
      ASSERT_TRUE(g.defined()) << "slq " << slq << ": no gradient for " << p.key();
      EXPECT_GT(g.abs().sum().item<double>(), 0) << "slq " << slq << ": zero gradient for " << p.key();
      if (p.key().rfind("decoder_time.", 0) == 0) {
        // Each output time's vector gets a gradient of its own (they start at zero).
        EXPECT_TRUE(g.abs().sum(1).gt(0).all().item<bool>()) << p.key() << ": a time without gradient";
      }
    }
    EXPECT_GT(checked, 100);
  }
}

// The present frame and the oldest frame both drive every output time (time folded into channels).
TEST(StptModel, EveryInputFrameReachesEveryOutputTime) {
  torch::manual_seed(0);
  const model::TemporalShape shape = Shape(8, 12, 12);
  StptModel model(Config(shape, true, true));
  model->eval();
  const torch::Tensor bev = torch::randn({1, 3, 8, 12, 12}, torch::requires_grad());
  const torch::Tensor out = model->forward(bev, torch::randn({1, 8, 12, 12}));
  for (int64_t t = 0; t < 5; ++t) {
    const torch::Tensor g = torch::autograd::grad({out.select(1, t).sum()}, {bev}, {}, /*retain_graph=*/true)[0];
    for (int64_t f = 0; f < 3; ++f) EXPECT_GT(g.select(1, f).abs().sum().item<double>(), 0) << "t " << t << " f " << f;
  }
}

}  // namespace
}  // namespace tbp::plugins::stpt
