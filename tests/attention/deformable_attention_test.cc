// MsDeformAttn: the three implementations agree with each other and with hand-computed
// values; the fused backward matches autograd through grid_sample and finite differences.
#include "model/attention/deformable_attention.h"
#include "tests/attention/attention_cases.h"

#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <string>

namespace tbp::model {
namespace {

using testing::Case;
using testing::Grads;
using testing::Inputs;
using testing::TotalPixels;

// Locations drawn from [lo, hi]: the default range reaches past the image on every side, so
// some samples are partly or fully in the zero padding.
Inputs MakeInputs(const Case& c, at::ScalarType dtype, uint64_t seed, double lo = -0.2, double hi = 1.2) {
  torch::manual_seed(seed);
  const auto opts = torch::TensorOptions().dtype(dtype);
  const int64_t levels = static_cast<int64_t>(c.shapes.size());
  Inputs in;
  in.shapes = c.shapes;
  in.value = torch::randn({c.bv, TotalPixels(c.shapes), c.hh, c.cd}, opts);
  in.loc = torch::rand({c.bv, c.nq, c.hh, levels, c.p, 2}, opts) * (hi - lo) + lo;
  in.attn =
      torch::softmax(torch::randn({c.bv, c.nq, c.hh, levels * c.p}, opts), -1).view({c.bv, c.nq, c.hh, levels, c.p});
  return in;
}

at::Tensor Attend(MsDeformAttnImpl impl, const Inputs& in, int64_t chunk = 4096) {
  MsDeformAttnOptions o;
  o.impl = impl;
  o.query_chunk = chunk;
  return MsDeformAttn(in.value, in.shapes, {}, in.loc, in.attn, o);
}

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a.to(at::kDouble) - b.to(at::kDouble)).abs().max().item<double>();
}

const std::vector<Case>& Cases() { return testing::SweptCases(); }

TEST(MsDeformAttnTest, ForwardAllImplsAgreeFloat64) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Inputs in = MakeInputs(Cases()[i], at::kDouble, 10 + i);
    const at::Tensor naive = Attend(MsDeformAttnImpl::kNaive, in);
    const at::Tensor ref = Attend(MsDeformAttnImpl::kReference, in);
    const at::Tensor fused = Attend(MsDeformAttnImpl::kFused, in);
    const auto& c = Cases()[i];
    ASSERT_EQ(naive.sizes(), (at::IntArrayRef{c.bv, c.nq, c.hh * c.cd}));
    EXPECT_GT(naive.abs().max().item<double>(), 0.1);  // not trivially all zero
    EXPECT_LT(MaxAbsDiff(ref, naive), 1e-10);
    EXPECT_LT(MaxAbsDiff(fused, naive), 1e-10);
  }
}

TEST(MsDeformAttnTest, ForwardAllImplsAgreeFloat32) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Inputs in = MakeInputs(Cases()[i], at::kFloat, 20 + i);
    const at::Tensor naive = Attend(MsDeformAttnImpl::kNaive, in);
    EXPECT_EQ(naive.scalar_type(), at::kFloat);
    EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kReference, in), naive), 1e-5);
    EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kFused, in), naive), 1e-5);
  }
}

// Hand-computed: one 2x2 level, values 1,2,3,4 (row-major). The image centre (0.5, 0.5) is
// equidistant from the four pixel centres: mean 2.5. u = 0.25 is pixel x = 0 exactly, so
// (0.25, 0.75) is pixel (x=0, y=1) = 3. Pins the convention (x along width, pixel = u·w−0.5)
// for all three paths, including the naive oracle.
TEST(MsDeformAttnTest, HandComputedBilinear) {
  Inputs in;
  in.shapes = {{2, 2}};
  in.value = torch::tensor({1.0, 2.0, 3.0, 4.0}, torch::kDouble).view({1, 4, 1, 1});
  in.loc = torch::tensor({0.5, 0.5, 0.25, 0.75, 0.75, 0.25}, torch::kDouble).view({1, 3, 1, 1, 1, 2});
  in.attn = torch::full({1, 3, 1, 1, 1}, 2.0, torch::kDouble);
  const at::Tensor expect = torch::tensor({5.0, 6.0, 4.0}, torch::kDouble).view({1, 3, 1});
  for (auto impl : {MsDeformAttnImpl::kNaive, MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused}) {
    SCOPED_TRACE(static_cast<int>(impl));
    EXPECT_LT(MaxAbsDiff(Attend(impl, in), expect), 1e-12);
  }
}

// Exactly on the outer edges: u = 0 is half a pixel outside the first centre, so a constant
// map gives 0.5 (half the footprint is zero padding) and a corner (0, 0) gives 0.25.
TEST(MsDeformAttnTest, BorderLocationsHalfPadding) {
  Inputs in;
  in.shapes = {{3, 5}};
  in.value = torch::ones({1, 15, 1, 2}, torch::kDouble);
  in.loc = torch::tensor({0.0, 0.5, 1.0, 0.5, 0.5, 0.0, 0.5, 1.0, 0.0, 0.0, 1.0, 1.0}, torch::kDouble)
               .view({1, 6, 1, 1, 1, 2});
  in.attn = torch::ones({1, 6, 1, 1, 1}, torch::kDouble);
  const at::Tensor expect =
      torch::tensor({0.5, 0.5, 0.5, 0.5, 0.25, 0.25}, torch::kDouble).view({1, 6, 1}).expand({1, 6, 2});
  for (auto impl : {MsDeformAttnImpl::kNaive, MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused}) {
    SCOPED_TRACE(static_cast<int>(impl));
    EXPECT_LT(MaxAbsDiff(Attend(impl, in), expect), 1e-12);
  }
  // Random values, same border locations: the three paths still agree.
  in.value = torch::randn({1, 15, 1, 2}, torch::kDouble);
  const at::Tensor naive = Attend(MsDeformAttnImpl::kNaive, in);
  EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kReference, in), naive), 1e-10);
  EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kFused, in), naive), 1e-10);
}

// A sample further than one pixel outside contributes exactly zero, including huge and
// non-finite locations (points behind a camera), and their gradients are finite zeros.
TEST(MsDeformAttnTest, PointsOutsideContributeZero) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Inputs in;
  in.shapes = {{4, 4}, {2, 2}};
  in.value = torch::randn({1, 20, 1, 3}, torch::kDouble);
  // (u, v) pairs: left, right, above, below by > 1/(2·w) on both levels, huge, inf, NaN.
  const std::vector<double> uv = {-0.3, 0.5,   1.3, 0.5, 0.5, -0.26, 0.5, 1.26,
                                  1e30, -1e30, inf, 0.5, nan, 0.5,   0.5, -inf};
  const int64_t nq = static_cast<int64_t>(uv.size()) / 2;
  in.loc = torch::tensor(uv, torch::kDouble).view({1, nq, 1, 1, 1, 2}).expand({1, nq, 1, 2, 1, 2}).contiguous();
  in.attn = torch::ones({1, nq, 1, 2, 1}, torch::kDouble);
  for (auto impl : {MsDeformAttnImpl::kNaive, MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused}) {
    SCOPED_TRACE(static_cast<int>(impl));
    EXPECT_EQ(Attend(impl, in).abs().max().item<double>(), 0.0);
  }
  for (auto impl : {MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused}) {
    SCOPED_TRACE(static_cast<int>(impl));
    Inputs g = in;
    g.value = in.value.clone().requires_grad_();
    g.loc = in.loc.clone().requires_grad_();
    g.attn = in.attn.clone().requires_grad_();
    Attend(impl, g).sum().backward();
    for (const at::Tensor& t : {g.value.grad(), g.loc.grad(), g.attn.grad()}) {
      EXPECT_TRUE(torch::isfinite(t).all().item<bool>());
      EXPECT_EQ(t.abs().max().item<double>(), 0.0);
    }
  }
}

Grads Gradients(MsDeformAttnImpl impl, const Inputs& in, const at::Tensor& grad_out, int64_t chunk = 4096) {
  Inputs g = in;
  g.value = in.value.clone().requires_grad_();
  g.loc = in.loc.clone().requires_grad_();
  g.attn = in.attn.clone().requires_grad_();
  Attend(impl, g, chunk).backward(grad_out);
  return {g.value.grad(), g.loc.grad(), g.attn.grad()};
}

TEST(MsDeformAttnTest, FusedGradientsMatchReference) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Case& c = Cases()[i];
    const Inputs in = MakeInputs(c, at::kDouble, 30 + i);
    const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
    const Grads ref = Gradients(MsDeformAttnImpl::kReference, in, go);
    const Grads fused = Gradients(MsDeformAttnImpl::kFused, in, go);
    EXPECT_GT(ref.loc.abs().max().item<double>(), 1e-3);  // the check has something to see
    EXPECT_LT(MaxAbsDiff(fused.value, ref.value), 1e-10);
    EXPECT_LT(MaxAbsDiff(fused.loc, ref.loc), 1e-10);
    EXPECT_LT(MaxAbsDiff(fused.attn, ref.attn), 1e-10);
  }
}

// Central differences on <fused(v, s, a), go> for every input element. Random locations
// (partly outside the image) avoid the bilinear kinks at pixel centres with probability ~1.
TEST(MsDeformAttnTest, FusedBackwardMatchesFiniteDifferences) {
  const Case c{{{3, 4}, {2, 2}}, 1, 3, 2, 2, 3};
  const Inputs in = MakeInputs(c, at::kDouble, 40);
  const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
  const Grads analytic = Gradients(MsDeformAttnImpl::kFused, in, go);
  const double eps = 1e-6;
  auto objective = [&](const Inputs& x) {
    at::NoGradGuard no_grad;
    return (Attend(MsDeformAttnImpl::kFused, x) * go).sum().item<double>();
  };
  auto check = [&](at::Tensor Inputs::*member, const at::Tensor& grad, const char* name) {
    SCOPED_TRACE(name);
    const at::Tensor flat_grad = grad.reshape(-1);
    const int64_t n = flat_grad.numel();
    for (int64_t k = 0; k < n; ++k) {
      Inputs plus = in, minus = in;
      plus.*member = (in.*member).clone();
      minus.*member = (in.*member).clone();
      (plus.*member).view(-1)[k] += eps;
      (minus.*member).view(-1)[k] -= eps;
      const double numeric = (objective(plus) - objective(minus)) / (2 * eps);
      const double got = flat_grad[k].item<double>();
      EXPECT_NEAR(got, numeric, 1e-6 + 1e-5 * std::abs(numeric)) << "element " << k;
    }
  };
  check(&Inputs::value, analytic.value, "value");
  check(&Inputs::loc, analytic.loc, "sampling_locations");
  check(&Inputs::attn, analytic.attn, "attention_weights");
}

TEST(MsDeformAttnTest, ChunkedReferenceEqualsUnchunked) {
  const Case c{{{5, 6}, {2, 3}}, 2, 11, 2, 3, 4};
  const Inputs in = MakeInputs(c, at::kDouble, 50);
  const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
  const at::Tensor whole = Attend(MsDeformAttnImpl::kReference, in, /*chunk=*/0);
  const Grads gw = Gradients(MsDeformAttnImpl::kReference, in, go, 0);
  for (int64_t chunk : {1, 3, 4, 11, 100}) {  // uneven last chunk, exact fit, larger than Nq
    SCOPED_TRACE(chunk);
    EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kReference, in, chunk), whole), 1e-12);
    const Grads gc = Gradients(MsDeformAttnImpl::kReference, in, go, chunk);
    EXPECT_LT(MaxAbsDiff(gc.value, gw.value), 1e-12);
    EXPECT_LT(MaxAbsDiff(gc.loc, gw.loc), 1e-12);
    EXPECT_LT(MaxAbsDiff(gc.attn, gw.attn), 1e-12);
  }
}

// The default thread count may be 1 on small machines; force several so the parallel_for
// splits (forward over batch·query, backward over batch·head) and the scatter-add run
// concurrently, then compare with the single-threaded reference.
TEST(MsDeformAttnTest, FusedMultiThreadedMatchesReference) {
  const int saved = at::get_num_threads();
  at::set_num_threads(4);
  const Case c{{{6, 7}, {3, 4}}, 3, 120, 3, 4, 5};
  const Inputs in = MakeInputs(c, at::kDouble, 90);
  const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
  const Grads fused = Gradients(MsDeformAttnImpl::kFused, in, go);
  const at::Tensor out = Attend(MsDeformAttnImpl::kFused, in);
  const int threads_used = at::get_num_threads();
  at::set_num_threads(saved);
  EXPECT_GT(threads_used, 1);
  const Grads ref = Gradients(MsDeformAttnImpl::kReference, in, go);
  EXPECT_LT(MaxAbsDiff(out, Attend(MsDeformAttnImpl::kNaive, in)), 1e-10);
  EXPECT_LT(MaxAbsDiff(fused.value, ref.value), 1e-10);
  EXPECT_LT(MaxAbsDiff(fused.loc, ref.loc), 1e-10);
  EXPECT_LT(MaxAbsDiff(fused.attn, ref.attn), 1e-10);
}

// Inputs that are views with odd strides go through .contiguous() in the fused path.
TEST(MsDeformAttnTest, NonContiguousInputs) {
  const Case c{{{4, 5}, {2, 3}}, 2, 6, 2, 3, 4};
  const Inputs in = MakeInputs(c, at::kDouble, 60);
  Inputs nc = in;
  nc.value = in.value.transpose(0, 2).contiguous().transpose(0, 2);
  nc.loc = in.loc.transpose(1, 4).contiguous().transpose(1, 4);
  ASSERT_FALSE(nc.value.is_contiguous());
  const at::Tensor naive = Attend(MsDeformAttnImpl::kNaive, in);
  EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kFused, nc), naive), 1e-10);
  EXPECT_LT(MaxAbsDiff(Attend(MsDeformAttnImpl::kReference, nc), naive), 1e-10);
}

TEST(MsDeformAttnTest, TensorLevelTableMatchesVectorForm) {
  const Case c{{{4, 5}, {2, 3}}, 1, 4, 2, 2, 3};
  const Inputs in = MakeInputs(c, at::kDouble, 70);
  const at::Tensor shapes = torch::tensor({4, 5, 2, 3}, torch::kLong).view({2, 2});
  const at::Tensor starts = torch::tensor({0, 20}, torch::kLong);
  const at::Tensor a = MsDeformAttn(in.value, shapes, starts, in.loc, in.attn);
  const at::Tensor b = MsDeformAttn(in.value, in.shapes, {0, 20}, in.loc, in.attn);
  EXPECT_EQ(MaxAbsDiff(a, b), 0.0);
  EXPECT_EQ(MaxAbsDiff(MsDeformAttn(in.value, shapes, at::Tensor(), in.loc, in.attn), b), 0.0);
}

void ExpectErrorContains(const std::function<void()>& fn, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "no error; expected one containing \"" << needle << "\"";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(MsDeformAttnTest, MismatchedArgumentsGiveClearErrors) {
  const Case c{{{4, 5}, {2, 3}}, 2, 4, 2, 2, 3};
  const Inputs in = MakeInputs(c, at::kDouble, 80);
  for (auto impl : {MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused, MsDeformAttnImpl::kNaive}) {
    SCOPED_TRACE(static_cast<int>(impl));
    MsDeformAttnOptions o;
    o.impl = impl;
    // Wrong head count in the locations.
    ExpectErrorContains(
        [&] { MsDeformAttn(in.value, in.shapes, {}, in.loc.narrow(2, 0, 1), in.attn.narrow(2, 0, 1), o); },
        "in Bv (dim 0) or Hh (dim 2)");
    // Level count disagrees with the locations.
    ExpectErrorContains(
        [&] {
          MsDeformAttn(in.value, {{4, 5}, {2, 3}, {1, 1}}, {}, in.loc, in.attn, o);
        },
        "levels (dim 3)");
    // Level table does not cover value.
    ExpectErrorContains([&] { MsDeformAttn(in.value, {{4, 5}, {2, 2}}, {}, in.loc, in.attn, o); }, "sum to 24");
    ExpectErrorContains([&] { MsDeformAttn(in.value, in.shapes, {0, 19}, in.loc, in.attn, o); }, "level_start_index");
    // Weights and locations disagree in P.
    ExpectErrorContains([&] { MsDeformAttn(in.value, in.shapes, {}, in.loc, in.attn.narrow(4, 0, 1), o); },
                        "attention_weights");
    ExpectErrorContains([&] { MsDeformAttn(in.value.to(at::kFloat), in.shapes, {}, in.loc, in.attn, o); },
                        "dtype mismatch");
    ExpectErrorContains([&] { MsDeformAttn(in.value.flatten(2), in.shapes, {}, in.loc, in.attn, o); },
                        "value must be [Bv, Nv, Hh, Cd]");
  }
}

// value, sampling_locations and attention_weights share one device, the CPU or a CUDA one.
// The meta device stands in for "another device": a CPU-only LibTorch makes no CUDA tensors.
TEST(MsDeformAttnTest, TensorsMustShareOneDevice) {
  const Case c{{{4, 5}, {2, 3}}, 1, 3, 2, 2, 3};
  const Inputs in = MakeInputs(c, at::kDouble, 85);
  auto on_meta = [](const at::Tensor& t) { return at::empty(t.sizes(), t.options().device(at::kMeta)); };
  ExpectErrorContains([&] { MsDeformAttn(in.value, in.shapes, {}, on_meta(in.loc), in.attn); },
                      "sampling_locations is on meta but value is on cpu");
  ExpectErrorContains([&] { MsDeformAttn(in.value, in.shapes, {}, in.loc, on_meta(in.attn)); },
                      "attention_weights is on meta but value is on cpu");
  ExpectErrorContains([&] { MsDeformAttn(on_meta(in.value), in.shapes, {}, on_meta(in.loc), on_meta(in.attn)); },
                      "value must be a CPU or CUDA tensor, got one on meta");
}

}  // namespace
}  // namespace tbp::model
