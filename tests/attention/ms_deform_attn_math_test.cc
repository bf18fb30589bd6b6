// MsDeformAttnMath: the CUDA kernels' per-thread bodies (model/attention/ms_deform_attn_math.h)
// run on the CPU, one index at a time over the same index space as the kernels' grids, against
// the naive loop (forward) and grid_sample's autograd (backward) in double, and against the
// fused CPU kernel in float. What the device adds on top (the grid-stride loop, atomicAdd) is
// thin, so this covers the CUDA kernels' arithmetic on machines without a GPU.
#include "model/attention/ms_deform_attn_math.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <vector>

#include "model/attention/deformable_attention.h"
#include "tests/attention/attention_cases.h"

namespace tbp::model {
namespace {

using testing::Case;
using testing::Grads;
using testing::Inputs;
using testing::TotalPixels;

namespace math = ms_deform_math;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Coordinates mixed into every case: the image edges and pixel centres (dyadic, so every path's
// pixel arithmetic is exact and all take the same side of a bilinear kink), the clamp's ends,
// beyond the clamp, and non-finite.
const std::vector<double>& SpecialCoordinates() {
  static const std::vector<double> values = {0.0, 1.0,  0.5, 0.25,  0.75, 0.125, -2.0,  3.0, -0.5,
                                             1.5, -7.0, 5.0, -1e30, 1e30, kInf,  -kInf, kNan};
  return values;
}

// Locations: uniform over [-0.2, 1.2] (partly in the zero padding), about a third of the
// coordinates replaced by special ones; weights: a softmax with about 15% exact zeros (masked).
Inputs MakeInputs(const Case& c, at::ScalarType dtype, uint64_t seed) {
  torch::manual_seed(seed);
  const int64_t levels = static_cast<int64_t>(c.shapes.size());
  Inputs in;
  in.shapes = c.shapes;
  in.value = torch::randn({c.bv, TotalPixels(c.shapes), c.hh, c.cd}, torch::kDouble).to(dtype);
  const at::Tensor uniform = torch::rand({c.bv, c.nq, c.hh, levels, c.p, 2}, torch::kDouble) * 1.4 - 0.2;
  const at::Tensor special = torch::tensor(SpecialCoordinates(), torch::kDouble);
  const at::Tensor pick = torch::randint(special.numel(), {uniform.numel()}, torch::kLong);
  const at::Tensor use_special = torch::rand(uniform.sizes(), torch::kDouble) < 0.35;
  in.loc = torch::where(use_special, special.index_select(0, pick).view(uniform.sizes()), uniform).to(dtype);
  const at::Tensor logits = torch::randn({c.bv, c.nq, c.hh, levels * c.p}, torch::kDouble);
  const at::Tensor kept = (torch::rand(logits.sizes(), torch::kDouble) >= 0.15).to(torch::kDouble);
  in.attn = (torch::softmax(logits, -1) * kept).view({c.bv, c.nq, c.hh, levels, c.p}).to(dtype);
  return in;
}

const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {
      {{{3, 4}}, 1, 5, 1, 1, 1},                          // one of everything
      {{{4, 5}, {2, 3}}, 2, 7, 2, 3, 4},                  // two levels
      {{{5, 7}, {3, 3}, {1, 2}}, 2, 9, 3, 4, 5},          // a 1-row level
      {{{2, 2}, {4, 4}, {1, 1}, {8, 2}}, 1, 8, 2, 2, 3},  // even sizes: special u hit pixel centres
  };
  return cases;
}

// The table the CUDA entry point builds, from the same flat (h, w) list.
math::LevelTable LevelTableOf(const SpatialShapes& shapes) {
  std::vector<int64_t> flat;
  for (const auto& [h, w] : shapes) {
    flat.push_back(h);
    flat.push_back(w);
  }
  return math::MakeLevelTable(flat.data(), static_cast<int64_t>(shapes.size()));
}

math::Dims DimsOf(const Inputs& in) {
  return {in.value.size(0), in.value.size(1), in.value.size(2), in.value.size(3), in.loc.size(1), in.loc.size(4)};
}

// The forward kernel's grid, one index after the other. The output starts as NaN, so an
// element no thread writes fails the comparison.
template <typename T>
at::Tensor ForwardThreads(const Inputs& in) {
  const at::Tensor v = in.value.contiguous(), s = in.loc.contiguous(), a = in.attn.contiguous();
  const math::Dims d = DimsOf(in);
  at::Tensor out = at::full({d.batch, d.num_query, d.heads * d.channels}, kNan, v.options());
  const math::ForwardArgs<T> args{
      d, LevelTableOf(in.shapes), v.data_ptr<T>(), s.data_ptr<T>(), a.data_ptr<T>(), out.data_ptr<T>()};
  const int64_t total = math::ForwardThreadCount(d);
  for (int64_t i = 0; i < total; ++i) math::ForwardOutputElement(args, i);
  return out;
}

// What atomicAdd is on the device, sequential on the CPU.
struct PlainAdd {
  template <typename T>
  void operator()(T* address, T amount) const {
    *address += amount;
  }
};

// The backward kernel's grid, in index order or reversed (another order the atomics may land in).
template <typename T>
Grads BackwardThreads(const Inputs& in, const at::Tensor& grad_out, bool reversed = false) {
  const at::Tensor v = in.value.contiguous(), s = in.loc.contiguous(), a = in.attn.contiguous();
  const at::Tensor go = grad_out.contiguous();
  Grads g{at::zeros_like(v), at::full_like(s, kNan), at::full_like(a, kNan)};
  const math::Dims d = DimsOf(in);
  const math::LevelTable levels = LevelTableOf(in.shapes);
  const math::BackwardArgs<T> args{d,
                                   levels,
                                   v.data_ptr<T>(),
                                   s.data_ptr<T>(),
                                   a.data_ptr<T>(),
                                   go.data_ptr<T>(),
                                   g.value.data_ptr<T>(),
                                   g.loc.data_ptr<T>(),
                                   g.attn.data_ptr<T>()};
  const int64_t total = math::BackwardThreadCount(d, levels);
  for (int64_t k = 0; k < total; ++k) math::BackwardOneSample(args, reversed ? total - 1 - k : k, PlainAdd{});
  return g;
}

template <typename Impl>
Grads AutogradGradients(const Inputs& in, const at::Tensor& grad_out, Impl impl) {
  const at::Tensor v = in.value.clone().requires_grad_();
  const at::Tensor s = in.loc.clone().requires_grad_();
  const at::Tensor a = in.attn.clone().requires_grad_();
  impl(v, s, a).backward(grad_out);
  return {v.grad(), s.grad(), a.grad()};
}

Grads ReferenceGradients(const Inputs& in, const at::Tensor& grad_out) {
  return AutogradGradients(in, grad_out, [&](const at::Tensor& v, const at::Tensor& s, const at::Tensor& a) {
    return MsDeformAttnReference(v, in.shapes, s, a, /*query_chunk=*/0);
  });
}

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a.to(at::kDouble) - b.to(at::kDouble)).abs().max().item<double>();  // NaN anywhere: NaN
}

double MaxAbs(const at::Tensor& t) { return t.abs().max().item<double>(); }

TEST(MsDeformAttnMath, ClampSendsNonFiniteAndFarPointsToTheEnds) {
  bool ok = true;
  EXPECT_EQ(math::ClampLoc(kNan, &ok), -2.0);
  EXPECT_FALSE(ok);
  EXPECT_EQ(math::ClampLoc(kInf, &ok), 3.0);
  EXPECT_FALSE(ok);
  EXPECT_EQ(math::ClampLoc(-1e30f, &ok), -2.0f);
  EXPECT_FALSE(ok);
  EXPECT_EQ(math::ClampLoc(3.0, &ok), 3.0);  // the ends are inside: the gradient passes
  EXPECT_TRUE(ok);
  EXPECT_EQ(math::ClampLoc(0.3f, &ok), 0.3f);
  EXPECT_TRUE(ok);
}

// u = 0.25 on a width of 2 is pixel centre x = 0 exactly; u = 0 is half a pixel left of the first
// centre (x = -0.5), so the footprint starts at -1, in the padding, half-way across.
TEST(MsDeformAttnMath, FootprintFollowsGridSampleConvention) {
  const math::Footprint<double> centre = math::MakeFootprint(0.25, 0.75, 2, 2);
  EXPECT_EQ(centre.x0, 0);
  EXPECT_EQ(centre.y0, 1);
  EXPECT_EQ(centre.fx, 0.0);
  EXPECT_EQ(centre.fy, 0.0);
  const math::Footprint<float> edge = math::MakeFootprint(0.0f, 1.0f, 4, 3);
  EXPECT_EQ(edge.x0, -1);
  EXPECT_EQ(edge.y0, 2);
  EXPECT_EQ(edge.fx, 0.5f);
  EXPECT_EQ(edge.fy, 0.5f);
}

TEST(MsDeformAttnMath, ForwardThreadsEqualNaive) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Inputs in = MakeInputs(Cases()[i], at::kDouble, 100 + i);
    const at::Tensor naive = MsDeformAttnNaive(in.value, in.shapes, in.loc, in.attn);
    EXPECT_GT(MaxAbs(naive), 0.05);  // not trivially all zero
    EXPECT_LT(MaxAbsDiff(ForwardThreads<double>(in), naive), 1e-10);
  }
}

// The whole head in one call (channels = D) is the per-channel threads' sum, bit for bit.
TEST(MsDeformAttnMath, WholeHeadAccumulationEqualsPerChannelThreads) {
  const Case& c = Cases()[2];
  const Inputs in = MakeInputs(c, at::kDouble, 150);
  const math::Dims d = DimsOf(in);
  const math::LevelTable levels = LevelTableOf(in.shapes);
  const int64_t samples = levels.count * d.points, pixel_stride = d.heads * d.channels;
  at::Tensor out = at::zeros({d.batch, d.num_query, pixel_stride}, torch::kDouble);
  for (int64_t bqh = 0; bqh < d.batch * d.num_query * d.heads; ++bqh) {
    const int64_t b = bqh / (d.heads * d.num_query), h = bqh % d.heads;
    math::AccumulateQueryHead(levels, d.points,
                              in.value.data_ptr<double>() + b * d.num_value * pixel_stride + h * d.channels,
                              pixel_stride, d.channels, in.loc.data_ptr<double>() + bqh * samples * 2,
                              in.attn.data_ptr<double>() + bqh * samples, out.data_ptr<double>() + bqh * d.channels);
  }
  EXPECT_EQ(MaxAbsDiff(out, ForwardThreads<double>(in)), 0.0);
}

TEST(MsDeformAttnMath, BackwardThreadsEqualReferenceGradients) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Case& c = Cases()[i];
    const Inputs in = MakeInputs(c, at::kDouble, 200 + i);
    const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
    const Grads ref = ReferenceGradients(in, go);
    const Grads got = BackwardThreads<double>(in, go);
    EXPECT_GT(MaxAbs(ref.loc), 1e-3);  // the comparisons have something to see
    EXPECT_GT(MaxAbs(ref.value), 1e-3);
    EXPECT_LT(MaxAbsDiff(got.value, ref.value), 1e-10);
    EXPECT_LT(MaxAbsDiff(got.loc, ref.loc), 1e-10);
    EXPECT_LT(MaxAbsDiff(got.attn, ref.attn), 1e-10);
  }
}

// The determinism statement of ms_deform_attn_cuda_launch.h: the order in which threads run
// leaves the location and weight gradients bit for bit the same; grad wrt value moves only
// by rounding.
TEST(MsDeformAttnMath, ThreadOrderOnlyChangesValueGradientRounding) {
  const Case& c = Cases()[2];
  const Inputs in = MakeInputs(c, at::kFloat, 250);
  const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kFloat);
  const Grads forward_order = BackwardThreads<float>(in, go);
  const Grads reverse_order = BackwardThreads<float>(in, go, /*reversed=*/true);
  EXPECT_EQ(MaxAbsDiff(forward_order.loc, reverse_order.loc), 0.0);
  EXPECT_EQ(MaxAbsDiff(forward_order.attn, reverse_order.attn), 0.0);
  EXPECT_LT(MaxAbsDiff(forward_order.value, reverse_order.value), 1e-5);
}

// Only far-out and non-finite locations: the output and every gradient are exact zeros.
TEST(MsDeformAttnMath, OutsideAndNonFiniteSamplesContributeZero) {
  Inputs in;
  in.shapes = {{4, 4}, {2, 2}};
  in.value = torch::randn({1, 20, 1, 3}, torch::kDouble);
  const std::vector<double> uv = {-0.3, 0.5, 1.3,  0.5, 0.5, -0.26, 0.5,  1.26, 1e30, -1e30,
                                  kInf, 0.5, kNan, 0.5, 0.5, -kInf, -2.0, 3.0,  5.0,  -7.0};
  const int64_t nq = static_cast<int64_t>(uv.size()) / 2;
  in.loc = torch::tensor(uv, torch::kDouble).view({1, nq, 1, 1, 1, 2}).expand({1, nq, 1, 2, 1, 2}).contiguous();
  in.attn = torch::ones({1, nq, 1, 2, 1}, torch::kDouble);
  EXPECT_EQ(MaxAbs(ForwardThreads<double>(in)), 0.0);
  const Grads g = BackwardThreads<double>(in, torch::randn({1, nq, 3}, torch::kDouble));
  for (const at::Tensor& t : {g.value, g.loc, g.attn}) EXPECT_EQ(MaxAbs(t), 0.0);  // NaN fails too
}

// float: the CPU's fused kernel (its forward is the vectorised one, its backward the scalar
// ClampLoc/MakeFootprint this header holds) agrees to float rounding.
TEST(MsDeformAttnMath, FloatThreadsMatchFusedCpuKernel) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Case& c = Cases()[i];
    const Inputs in = MakeInputs(c, at::kFloat, 300 + i);
    const at::Tensor fused = MsDeformAttnFused(in.value, in.shapes, in.loc, in.attn);
    EXPECT_EQ(fused.scalar_type(), at::kFloat);
    EXPECT_LT(MaxAbsDiff(ForwardThreads<float>(in), fused), 1e-5);
    const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kFloat);
    const Grads ref = AutogradGradients(in, go, [&](const at::Tensor& v, const at::Tensor& s, const at::Tensor& a) {
      return MsDeformAttnFused(v, in.shapes, s, a);
    });
    const Grads got = BackwardThreads<float>(in, go);
    EXPECT_LT(MaxAbsDiff(got.value, ref.value), 1e-5);
    EXPECT_LT(MaxAbsDiff(got.loc, ref.loc), 1e-4);  // scaled by the level's width or height
    EXPECT_LT(MaxAbsDiff(got.attn, ref.attn), 1e-5);
  }
}

}  // namespace
}  // namespace tbp::model
