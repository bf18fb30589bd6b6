// Swin pieces of STPT (plugins/temporal_stpt/swin.h) against independent computations: the
// relative position index by hand, window partition by hand, and the (shifted, padded) window
// attention against a naive O(N^2) masked attention over all tokens of the map.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>

#include "plugins/temporal_stpt/swin.h"

namespace tbp::plugins::stpt {
namespace {

namespace F = torch::nn::functional;

// The relative bias table is tiny at init (std .02); make it matter.
void RandomizeBiasTable(WindowAttentionImpl& attn) {
  torch::NoGradGuard no_grad;
  attn.relative_position_bias_table.normal_(0.0, 1.0);
}

// Naive attention of every token of an H x W map to every token of the same-size memory map
// (query map b reads memory map b / R; memory undefined = self-attention), with the rule stated
// directly on map coordinates: key j is visible to query i iff j is a real token, i and j fall in
// the same ws x ws window of the map padded to multiples of ws and rolled by the shift, and the
// roll did not wrap between them (their offset in the rolled map equals their true offset). The
// bias is the table entry of the true offset. The shift is applied along an axis only when the
// padded axis holds more than one window.
torch::Tensor NaiveWindowAttention(WindowAttentionImpl& attn, const torch::Tensor& query, const torch::Tensor& memory,
                                   int64_t ws, int64_t shift) {
  const int64_t Bq = query.size(0), H = query.size(1), W = query.size(2), C = query.size(3);
  const int64_t heads = attn.heads(), hd = C / heads, n = H * W;
  const int64_t Hp = (H + ws - 1) / ws * ws, Wp = (W + ws - 1) / ws * ws;
  const int64_t sh = Hp > ws ? shift : 0, sw = Wp > ws ? shift : 0;
  const torch::Tensor table = attn.relative_position_bias_table.detach();
  torch::Tensor bias = torch::zeros({heads, n, n});
  torch::Tensor visible = torch::zeros({n, n}, torch::kBool);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t ri = i / W, ci = i % W, pri = ((ri - sh) % Hp + Hp) % Hp, pci = ((ci - sw) % Wp + Wp) % Wp;
    for (int64_t j = 0; j < n; ++j) {
      const int64_t rj = j / W, cj = j % W, prj = ((rj - sh) % Hp + Hp) % Hp, pcj = ((cj - sw) % Wp + Wp) % Wp;
      const bool same_window = pri / ws == prj / ws && pci / ws == pcj / ws;
      const bool no_wrap = pri - prj == ri - rj && pci - pcj == ci - cj;
      if (!same_window || !no_wrap) continue;
      visible[i][j] = true;
      const int64_t idx = (ri - rj + ws - 1) * (2 * ws - 1) + (ci - cj + ws - 1);
      for (int64_t h = 0; h < heads; ++h) bias[h][i][j] = table[idx][h];
    }
  }
  const int64_t R = memory.defined() ? Bq / memory.size(0) : 1;
  std::vector<torch::Tensor> outs;
  for (int64_t b = 0; b < Bq; ++b) {
    const torch::Tensor xq = query[b].reshape({n, C});
    torch::Tensor q, k, v;
    if (attn.cross()) {
      const torch::Tensor xm = memory[b / R].reshape({n, C});
      q = attn.q->forward(xq);
      const torch::Tensor kv = attn.kv->forward(xm);
      k = kv.narrow(1, 0, C);
      v = kv.narrow(1, C, C);
    } else {
      const torch::Tensor qkv = attn.qkv->forward(xq);
      q = qkv.narrow(1, 0, C);
      k = qkv.narrow(1, C, C);
      v = qkv.narrow(1, 2 * C, C);
    }
    std::vector<torch::Tensor> per_head;
    for (int64_t h = 0; h < heads; ++h) {
      const torch::Tensor qh = q.narrow(1, h * hd, hd) / std::sqrt(static_cast<double>(hd));
      torch::Tensor logits = qh.matmul(k.narrow(1, h * hd, hd).t()) + bias[h];
      logits = logits.masked_fill(visible.logical_not(), -std::numeric_limits<float>::infinity());
      per_head.push_back(torch::softmax(logits, 1).matmul(v.narrow(1, h * hd, hd)));
    }
    outs.push_back(attn.proj->forward(torch::cat(per_head, 1)).reshape({H, W, C}));
  }
  return torch::stack(outs);
}

TEST(RelativePositionIndex, WindowTwoByHand) {
  // Tokens (0,0) (0,1) (1,0) (1,1); idx = (dr + 1) * 3 + (dc + 1).
  const torch::Tensor expected =
      torch::tensor({4, 3, 1, 0, 5, 4, 2, 1, 7, 6, 4, 3, 8, 7, 5, 4}, torch::kLong).view({4, 4});
  EXPECT_TRUE(torch::equal(RelativePositionIndex(2), expected)) << RelativePositionIndex(2);
  // Window 4: the table has 49 rows, every one of them used, the diagonal is the centre (24).
  const torch::Tensor idx4 = RelativePositionIndex(4);
  EXPECT_EQ(idx4.sizes(), torch::IntArrayRef({16, 16}));
  EXPECT_EQ(std::get<0>(torch::_unique(idx4)).numel(), 49);
  EXPECT_TRUE(torch::equal(idx4.diagonal(), torch::full({16}, 24, torch::kLong)));
}

TEST(RelativePositionIndex, BiasGathersTheTableRows) {
  WindowAttention attn(4, 2, 2, false);
  {
    torch::NoGradGuard no_grad;
    // table[r, h] = 10 r + h.
    attn->relative_position_bias_table.copy_(torch::arange(9).unsqueeze(1) * 10 + torch::arange(2).unsqueeze(0));
  }
  const torch::Tensor bias = attn->RelativeBias();  // [2, 4, 4]
  ASSERT_EQ(bias.sizes(), torch::IntArrayRef({2, 4, 4}));
  // Token 1 = (0,1) vs token 2 = (1,0): dr = -1, dc = +1 -> row 2.
  EXPECT_FLOAT_EQ(bias[0][1][2].item<float>(), 20.f);
  EXPECT_FLOAT_EQ(bias[1][1][2].item<float>(), 21.f);
  // Token 3 = (1,1) vs token 0: dr = dc = +1 -> row 8.
  EXPECT_FLOAT_EQ(bias[1][3][0].item<float>(), 81.f);
}

TEST(WindowPartition, RowMajorWindowsAndRoundTrip) {
  const torch::Tensor x = torch::arange(2 * 8 * 8).to(torch::kFloat).view({2, 8, 8, 1});  // value = b*64 + r*8 + c
  const torch::Tensor w = WindowPartition(x, 4);
  ASSERT_EQ(w.sizes(), torch::IntArrayRef({8, 16, 1}));
  EXPECT_EQ(w[1][0][0].item<float>(), 4.f);           // window 1: rows 0-3, cols 4-7; token 0 = (0,4)
  EXPECT_EQ(w[1][5][0].item<float>(), 13.f);          // token 5 = (1,5)
  EXPECT_EQ(w[2][0][0].item<float>(), 32.f);          // window 2: rows 4-7, cols 0-3
  EXPECT_EQ(w[4][15][0].item<float>(), 64.f + 27.f);  // batch 1, window 0, token 15 = (3,3)
  EXPECT_TRUE(torch::equal(WindowReverse(w, 4, 8, 8), x));
}

TEST(WindowGeometry, PaddingAndShiftRules) {
  const WindowGeometry plain = MakeWindowGeometry(8, 8, 4, 0);
  EXPECT_FALSE(plain.allowed.defined());  // nothing to mask
  EXPECT_EQ(plain.num_windows, 4);
  const WindowGeometry g = MakeWindowGeometry(6, 7, 4, 2);
  EXPECT_EQ(g.Hp, 8);
  EXPECT_EQ(g.Wp, 8);
  EXPECT_EQ(g.shift_h, 2);
  ASSERT_TRUE(g.allowed.defined());
  EXPECT_EQ(g.allowed.sizes(), torch::IntArrayRef({4, 16, 16}));
  // A single window along an axis: no shift there.
  const WindowGeometry one = MakeWindowGeometry(3, 10, 4, 2);
  EXPECT_EQ(one.Hp, 4);
  EXPECT_EQ(one.shift_h, 0);
  EXPECT_EQ(one.shift_w, 2);
}

// (a) Shifted-window self-attention equals the naive masked attention over all 64 tokens.
TEST(ShiftedWindowAttention, SelfMatchesNaiveOnEightByEight) {
  torch::manual_seed(1);
  WindowAttention attn(8, 2, 4, false);
  RandomizeBiasTable(*attn);
  const torch::Tensor x = torch::randn({2, 8, 8, 8});
  torch::NoGradGuard no_grad;
  for (int64_t shift : {0, 2}) {
    const torch::Tensor fast = ShiftedWindowAttention(*attn, x, {}, MakeWindowGeometry(8, 8, 4, shift));
    const torch::Tensor naive = NaiveWindowAttention(*attn, x, {}, 4, shift);
    EXPECT_TRUE(torch::allclose(fast, naive, 1e-4, 1e-5))
        << "shift " << shift << ": max diff " << (fast - naive).abs().max().item<float>();
  }
  // The shift matters (the test would not see a wrong mask otherwise).
  EXPECT_FALSE(torch::allclose(ShiftedWindowAttention(*attn, x, {}, MakeWindowGeometry(8, 8, 4, 0)),
                               ShiftedWindowAttention(*attn, x, {}, MakeWindowGeometry(8, 8, 4, 2)), 1e-3, 1e-3));
}

// (a) The cross-attention variant: keys/values from the memory map, query batch = 2 x memory batch.
TEST(ShiftedWindowAttention, CrossMatchesNaiveWithSharedMemory) {
  torch::manual_seed(2);
  WindowAttention attn(8, 2, 4, true);
  RandomizeBiasTable(*attn);
  const torch::Tensor q = torch::randn({4, 8, 8, 8}), memory = torch::randn({2, 8, 8, 8});
  torch::NoGradGuard no_grad;
  const WindowGeometry g = MakeWindowGeometry(8, 8, 4, 2);
  const torch::Tensor fast = ShiftedWindowAttention(*attn, q, memory, g);
  EXPECT_TRUE(torch::allclose(fast, NaiveWindowAttention(*attn, q, memory, 4, 2), 1e-4, 1e-5));
  // Sharing the memory equals repeating it explicitly.
  EXPECT_TRUE(torch::allclose(fast, ShiftedWindowAttention(*attn, q, memory.repeat_interleave(2, 0), g), 1e-5, 1e-6));
}

// (b) Padding on a 6x7 map (window 4 -> 8x8 padded, shifted): whatever the padded positions
// hold, the real tokens' outputs are the same, and equal the naive attention over real tokens.
TEST(ShiftedWindowAttention, PaddedTokensNeverChangeRealTokens) {
  torch::manual_seed(3);
  for (bool cross : {false, true}) {
    WindowAttention attn(8, 2, 4, cross);
    RandomizeBiasTable(*attn);
    const torch::Tensor q = torch::randn({2, 6, 7, 8});
    const torch::Tensor memory = cross ? torch::randn({2, 6, 7, 8}) : torch::Tensor();
    torch::NoGradGuard no_grad;
    for (int64_t shift : {0, 2}) {
      const WindowGeometry g = MakeWindowGeometry(6, 7, 4, shift);
      const torch::Tensor zero_pad = ShiftedWindowAttention(*attn, q, memory, g, 0.0);
      EXPECT_EQ(zero_pad.sizes(), q.sizes());
      for (double fill : {1e4, -3e3, 0.5}) {
        const torch::Tensor other = ShiftedWindowAttention(*attn, q, memory, g, fill);
        EXPECT_TRUE(torch::allclose(zero_pad, other, 1e-6, 1e-7))
            << "cross " << cross << " shift " << shift << " fill " << fill << ": max diff "
            << (zero_pad - other).abs().max().item<float>();
      }
      const torch::Tensor naive = NaiveWindowAttention(*attn, q, memory, 4, shift);
      EXPECT_TRUE(torch::allclose(zero_pad, naive, 1e-4, 1e-5))
          << "cross " << cross << " shift " << shift << ": max diff " << (zero_pad - naive).abs().max().item<float>();
    }
  }
}

TEST(SwinBlock, PaddedGridKeepsShapeAndFiniteGradients) {
  torch::manual_seed(4);
  SwinBlockOptions o;
  o.dim = 8;
  o.heads = 2;
  o.shift = 2;
  o.cross_attention = true;
  SwinBlock block(o);
  const torch::Tensor x = torch::randn({2, 6, 7, 8}, torch::requires_grad()), memory = torch::randn({1, 6, 7, 8});
  const torch::Tensor y = block->forward(x, MakeWindowGeometry(6, 7, 4, 2), memory);
  EXPECT_EQ(y.sizes(), x.sizes());
  y.pow(2).sum().backward();
  EXPECT_TRUE(torch::isfinite(x.grad()).all().item<bool>());
  for (const auto& p : block->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(torch::isfinite(p.value().grad()).all().item<bool>()) << p.key();
  }
}

// A whole Swin block against its formula written out with the naive attention above, so the
// block's composition (pre-norm, residuals, the MLP of 4x GELU) has a reference that is not the
// block: encoder x += W-MSA(LN1 x); x += MLP(LN2 x); decoder x += W-MSA(LN1 x);
// x += W-CA(LN2 x, LN_m memory); x += MLP(LN3 x). The fused inference path (swin_inference_test)
// is compared with the block, so both rest on this.
TEST(SwinBlock, EqualsItsFormulaWrittenOut) {
  torch::manual_seed(6);
  for (const bool cross : {false, true}) {
    for (const int64_t shift : {0, 2}) {
      SwinBlockOptions o;
      o.dim = 8;
      o.heads = 2;
      o.window = 4;
      o.shift = shift;
      o.cross_attention = cross;
      o.fused_inference = false;
      SwinBlock block(o);
      block->eval();
      RandomizeBiasTable(*block->attn);
      if (cross) RandomizeBiasTable(*block->cross_attn);
      torch::NoGradGuard no_grad;
      for (auto& p : block->parameters()) p.add_(torch::randn_like(p) * 0.1);  // LayerNorms off identity too
      const torch::Tensor x = torch::randn({2, 6, 7, 8}), memory = torch::randn({2, 6, 7, 8});
      const torch::Tensor got = block->forward(x, MakeWindowGeometry(6, 7, 4, shift), cross ? memory : torch::Tensor());
      auto mlp = [&](const torch::Tensor& h) {
        const auto& fc1 = block->mlp->ptr<torch::nn::LinearImpl>(0);
        const auto& fc2 = block->mlp->ptr<torch::nn::LinearImpl>(2);
        EXPECT_EQ(fc1->weight.size(0), 32) << "hidden width 4 x dim";
        return torch::nn::functional::linear(torch::gelu(torch::nn::functional::linear(h, fc1->weight, fc1->bias)),
                                             fc2->weight, fc2->bias);
      };
      torch::Tensor want = x + NaiveWindowAttention(*block->attn, block->norm1(x), {}, 4, shift);
      if (cross) {
        want =
            want + NaiveWindowAttention(*block->cross_attn, block->norm2(want), block->norm_memory(memory), 4, shift);
        want = want + mlp(block->norm3(want));
      } else {
        want = want + mlp(block->norm2(want));
      }
      EXPECT_TRUE(torch::allclose(got, want, 1e-4, 1e-5))
          << (cross ? "decoder" : "encoder") << " block, shift " << shift << ": max diff "
          << (got - want).abs().max().item<float>();
    }
  }
}

TEST(DropPath, DropsWholeSamplesInTrainingOnly) {
  torch::manual_seed(5);
  const torch::Tensor x = torch::ones({64, 3, 2});
  EXPECT_TRUE(torch::equal(DropPath(x, 0.5, /*training=*/false), x));
  EXPECT_TRUE(torch::equal(DropPath(x, 0.0, /*training=*/true), x));
  const torch::Tensor y = DropPath(x, 0.5, /*training=*/true);
  // Each sample is all 0 or all 2 (= 1 / keep).
  const torch::Tensor per_sample_max = y.amax({1, 2}), per_sample_min = y.amin({1, 2});
  EXPECT_TRUE(torch::equal(per_sample_max, per_sample_min));
  EXPECT_TRUE((per_sample_max.eq(0) | per_sample_max.eq(2)).all().item<bool>());
  EXPECT_GT(per_sample_max.eq(0).sum().item<int64_t>(), 0);
  EXPECT_GT(per_sample_max.eq(2).sum().item<int64_t>(), 0);
}

}  // namespace
}  // namespace tbp::plugins::stpt
