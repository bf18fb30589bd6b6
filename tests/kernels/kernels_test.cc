// The inference kernels (model/kernels) against LibTorch computing the same thing: oneDNN
// dense layers (strides, activations, fused residual, inside a parallel region), LayerNorm,
// softmax (including logits far below the maximum), deformable sampling against the naive
// MsDeformAttn loop, and window attention against a masked softmax written with tensors.
#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>

#include "model/attention/deformable_attention.h"
#include "model/kernels/dense.h"
#include "model/kernels/module_kernels.h"
#include "model/kernels/vector_kernels.h"

namespace tbp::kernels {
namespace {

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a.to(at::kDouble) - b.to(at::kDouble)).abs().max().item<double>();
}

TEST(Dense, EqualsLinearWithStridesActivationsAndResidual) {
  torch::manual_seed(1);
  const int64_t rows = 37, in = 48, out = 20;
  const at::Tensor x = torch::randn({rows, in + 5});  // a column slice: stride in + 5
  const at::Tensor w = torch::randn({out, in}), b = torch::randn({out});
  const at::Tensor xs = x.narrow(1, 2, in);
  struct Case {
    Activation act;
    bool accumulate;
  };
  for (const Case c :
       {Case{Activation::kNone, false}, Case{Activation::kRelu, false}, Case{Activation::kGeluErf, false},
        Case{Activation::kNone, true}, Case{Activation::kRelu, true}}) {
    at::Tensor y = torch::randn({rows, out + 3});  // written into a column slice too
    const at::Tensor before = y.clone();
    Dense(xs.data_ptr<float>(), rows, in, in + 5, w.data_ptr<float>(), b.data_ptr<float>(), out,
          y.data_ptr<float>() + 1, out + 3, c.act, c.accumulate);
    at::Tensor expected = at::linear(xs, w, b);
    if (c.act == Activation::kRelu) expected = at::relu(expected);
    if (c.act == Activation::kGeluErf) expected = at::gelu(expected);
    if (c.accumulate) expected = expected + before.narrow(1, 1, out);
    EXPECT_LT(MaxAbsDiff(y.narrow(1, 1, out), expected), 1e-4)
        << "activation " << static_cast<int>(c.act) << " accumulate " << c.accumulate;
    // Columns outside the slice are untouched.
    EXPECT_TRUE(torch::equal(y.narrow(1, 0, 1), before.narrow(1, 0, 1)));
    EXPECT_TRUE(torch::equal(y.narrow(1, out + 1, 2), before.narrow(1, out + 1, 2)));
  }
}

TEST(Dense, NoBiasAndCallsFromInsideAParallelRegion) {
  torch::manual_seed(2);
  const int64_t chunks = 8, rows = 64, in = 32, out = 24;
  const at::Tensor x = torch::randn({chunks * rows, in}), w = torch::randn({out, in});
  at::Tensor y = torch::zeros({chunks * rows, out});
  const int saved = at::get_num_threads();
  at::set_num_threads(2);
  at::parallel_for(0, chunks, 1, [&](int64_t begin, int64_t end) {
    for (int64_t c = begin; c < end; ++c) {
      Dense(x.data_ptr<float>() + c * rows * in, rows, in, in, w.data_ptr<float>(), nullptr, out,
            y.data_ptr<float>() + c * rows * out, out);
    }
  });
  at::set_num_threads(saved);
  EXPECT_LT(MaxAbsDiff(y, at::matmul(x, w.t())), 1e-4);
}

TEST(Dense, RejectsABadShapeWithItsSizes) {
  float x[4] = {}, w[4] = {}, y[4] = {};
  try {
    Dense(x, 2, 2, 1, w, nullptr, 2, y, 2);  // in_stride 1 < in_features 2
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("2 rows, 2 -> 2 features, strides 1, 2"), std::string::npos) << e.what();
  }
}

TEST(DenseWeights, ReadsTheModulesCurrentWeights) {
  torch::manual_seed(3);
  torch::nn::Linear linear(6, 4);
  const at::Tensor x = torch::randn({5, 6});
  at::Tensor y = torch::empty({5, 4});
  const DenseWeights adapter(*linear);  // made before the weights change
  {
    torch::NoGradGuard no_grad;
    linear->weight.mul_(3.0);  // in place, as an optimiser step or a checkpoint load would
  }
  adapter.Apply(x.data_ptr<float>(), 5, 6, y.data_ptr<float>(), 4);
  torch::NoGradGuard no_grad;
  EXPECT_LT(MaxAbsDiff(y, linear->forward(x)), 1e-5);
}

TEST(LayerNormRows, EqualsLayerNorm) {
  torch::manual_seed(4);
  const at::Tensor x = torch::randn({19, 70}) * 3 + 1;
  const at::Tensor g = torch::randn({70}), b = torch::randn({70});
  at::Tensor y = torch::empty({19, 70});
  LayerNormRows(x.data_ptr<float>(), 70, 19, 70, g.data_ptr<float>(), b.data_ptr<float>(), 1e-5f, y.data_ptr<float>(),
                70);
  EXPECT_LT(MaxAbsDiff(y, at::layer_norm(x, {70}, g, b, 1e-5)), 2e-5);
}

TEST(SoftmaxGroups, EqualsSoftmaxTimesScaleAlsoFarBelowTheMaximum) {
  torch::manual_seed(5);
  for (const int64_t n : {1, 4, 8, 16, 32, 37}) {
    at::Tensor x = torch::randn({11, n}) * 20;  // spreads of hundreds: exp underflows for some
    x[0].fill_(0);
    if (n > 1) x[1][0] = -1e9;  // a masked logit
    const at::Tensor expected = torch::softmax(x, -1) * 0.5;
    SoftmaxGroups(x.data_ptr<float>(), 11, n, 0.5f);
    EXPECT_LT(MaxAbsDiff(x, expected), 1e-6) << "n " << n;
    EXPECT_TRUE(torch::allclose(x.sum(-1), torch::full({11}, 0.5), 1e-5, 1e-6)) << "n " << n;
    if (n > 1) EXPECT_EQ(x[1][0].item<float>(), 0.0f) << "exp of a masked logit is exactly 0";
  }
}

// DeformableSample is the sampling loop of MsDeformAttn: compare it with the naive loop (every
// pixel weighted by the bilinear hat function), zero weights and out-of-range locations included.
TEST(DeformableSample, EqualsTheNaiveMsDeformAttn) {
  const model::SpatialShapes shapes = {{5, 7}, {3, 4}};
  for (const int64_t cd : {32, 8, 5}) {
    torch::manual_seed(6 + cd);
    const int64_t nq = 23, hh = 3, levels = 2, p = 4, nv = 5 * 7 + 3 * 4;
    const at::Tensor value = torch::randn({1, nv, hh, cd});
    at::Tensor loc = torch::rand({1, nq, hh, levels, p, 2}) * 1.6 - 0.3;
    loc[0][0][0][0][0][0] = std::numeric_limits<float>::quiet_NaN();
    loc[0][1][0][0][0][1] = 1e7;
    at::Tensor attn = torch::softmax(torch::randn({1, nq, hh, levels * p}), -1).view({1, nq, hh, levels, p});
    attn[0][2][1][1][2] = 0;
    const at::Tensor expected = model::MsDeformAttnNaive(value, shapes, loc, attn);
    const SampleLevel lv[2] = {{value.data_ptr<float>(), 5, 7}, {value.data_ptr<float>() + 35 * hh * cd, 3, 4}};
    at::Tensor out = torch::zeros({nq, hh * cd});
    DeformableSample(lv, levels, hh, p, cd, hh * cd, nq, loc.data_ptr<float>(), hh * levels * p * 2,
                     attn.data_ptr<float>(), hh * levels * p, out.data_ptr<float>(), hh * cd);
    EXPECT_LT(MaxAbsDiff(out, expected[0]), 1e-5) << "channels " << cd;
  }
}

TEST(WindowAttentionHead, EqualsMaskedSoftmaxAttention) {
  torch::manual_seed(7);
  // 16 tokens with head widths 32 and 16 take the fixed-size vector path, the others the loops.
  for (const auto& [n, hd] : std::vector<std::pair<int64_t, int64_t>>{{16, 32}, {16, 16}, {16, 12}, {9, 12}}) {
    const at::Tensor qkv = torch::randn({n, 3 * hd});
    const at::Tensor bias = torch::randn({n, n});
    at::Tensor allowed = torch::rand({n, n}) > 0.3;
    allowed.diagonal().fill_(true);
    const at::Tensor q = qkv.narrow(1, 0, hd), k = qkv.narrow(1, hd, hd), v = qkv.narrow(1, 2 * hd, hd);
    const float scale = 1.0f / std::sqrt(static_cast<float>(hd));
    const at::Tensor logits = torch::matmul(q * scale, k.t()) + bias;
    const at::Tensor expected = torch::matmul(torch::softmax(logits.masked_fill(allowed.logical_not(), -1e9), -1), v);
    const at::Tensor mask = allowed.to(at::kByte).contiguous();
    at::Tensor out = torch::empty({n, hd});
    WindowAttentionHead(qkv.data_ptr<float>(), 3 * hd, qkv.data_ptr<float>() + hd, qkv.data_ptr<float>() + 2 * hd,
                        3 * hd, n, hd, scale, bias.data_ptr<float>(), mask.data_ptr<uint8_t>(), out.data_ptr<float>(),
                        hd);
    EXPECT_LT(MaxAbsDiff(out, expected), 1e-5) << "tokens " << n << " head width " << hd;
    WindowAttentionHead(qkv.data_ptr<float>(), 3 * hd, qkv.data_ptr<float>() + hd, qkv.data_ptr<float>() + 2 * hd,
                        3 * hd, n, hd, scale, nullptr, nullptr, out.data_ptr<float>(), hd);
    EXPECT_LT(MaxAbsDiff(out, torch::matmul(torch::softmax(torch::matmul(q * scale, k.t()), -1), v)), 1e-5);
  }
}

}  // namespace
}  // namespace tbp::kernels
