// MsDeformAttn on CUDA tensors against the CPU: every implementation choice (kFused and kNaive
// step aside to the CUDA kernel, kReference runs grid_sample on CUDA) gives the naive loop's
// forward in float64 and the fused CPU backward's gradients, including locations outside the
// image, huge ones and non-finite ones (points behind a camera), whose contributions and
// gradients are exact, finite zeros; float32 agrees with the float64 loop to 1e-4 of the
// output's scale. The CPU suite (tests/attention) holds the CPU implementations to each other,
// to hand-worked values and to finite differences; the case sizes here are its.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "model/attention/deformable_attention.h"
#include "tests/attention/attention_cases.h"
#include "tests/gpu/gpu_test_util.h"

namespace tbp::model {
namespace {

using gpu_testing::Cuda;
using gpu_testing::CudaTest;
using gpu_testing::ExpectMatches;
using testing::Case;
using testing::Grads;
using testing::Inputs;
using testing::TotalPixels;

const std::vector<Case>& Cases() { return testing::SweptCases(); }

// (u, v) pairs beyond each edge of a 4 x 4 and a 2 x 2 level by more than half a pixel, huge,
// infinite and NaN. 0.43 rather than 0.5 keeps every coordinate off a pixel centre (a kink of
// the bilinear weights) on the levels of Cases().
const std::vector<std::pair<double, double>>& SpecialLocations() {
  static const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  static const std::vector<std::pair<double, double>> special = {
      {-0.3, 0.43}, {1.3, 0.43}, {0.43, -0.26}, {0.43, 1.26}, {1e30, -1e30}, {inf, 0.43}, {nan, 0.43}, {0.43, -inf}};
  return special;
}

// Seeded float64 inputs on the CPU, locations in [-0.2, 1.2], and every fifth sampling point
// replaced by one of SpecialLocations().
Inputs MakeInputs(const Case& c, uint64_t seed) {
  const auto& special = SpecialLocations();
  torch::manual_seed(seed);
  const int64_t levels = static_cast<int64_t>(c.shapes.size());
  Inputs in;
  in.shapes = c.shapes;
  in.value = torch::randn({c.bv, TotalPixels(c.shapes), c.hh, c.cd}, torch::kDouble);
  in.loc = torch::rand({c.bv, c.nq, c.hh, levels, c.p, 2}, torch::kDouble) * 1.4 - 0.2;
  in.attn = torch::softmax(torch::randn({c.bv, c.nq, c.hh, levels * c.p}, torch::kDouble), -1)
                .view({c.bv, c.nq, c.hh, levels, c.p});
  const at::Tensor points = in.loc.view({-1, 2});
  for (int64_t i = 0, k = 0; i < points.size(0); i += 5, ++k) {
    points[i][0] = special[k % special.size()].first;
    points[i][1] = special[k % special.size()].second;
  }
  return in;
}

Inputs To(const Inputs& in, c10::Device device, at::ScalarType dtype) {
  return {in.value.to(device, dtype), in.loc.to(device, dtype), in.attn.to(device, dtype), in.shapes};
}

at::Tensor Attend(MsDeformAttnImpl impl, const Inputs& in) {
  MsDeformAttnOptions o;
  o.impl = impl;
  return MsDeformAttn(in.value, in.shapes, {}, in.loc, in.attn, o);
}

Grads Gradients(MsDeformAttnImpl impl, const Inputs& in, const at::Tensor& grad_out) {
  Inputs g = in;
  g.value = in.value.clone().requires_grad_();
  g.loc = in.loc.clone().requires_grad_();
  g.attn = in.attn.clone().requires_grad_();
  Attend(impl, g).backward(grad_out);
  return {g.value.grad(), g.loc.grad(), g.attn.grad()};
}

std::string ImplName(MsDeformAttnImpl impl) {
  switch (impl) {
    case MsDeformAttnImpl::kReference: return "kReference";
    case MsDeformAttnImpl::kFused: return "kFused";
    case MsDeformAttnImpl::kNaive: return "kNaive";
  }
  return "?";
}

constexpr MsDeformAttnImpl kImpls[] = {MsDeformAttnImpl::kReference, MsDeformAttnImpl::kFused,
                                       MsDeformAttnImpl::kNaive};

TEST_F(CudaTest, ForwardMatchesTheNaiveLoop) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Inputs in = MakeInputs(Cases()[i], 100 + i);
    const at::Tensor naive = Attend(MsDeformAttnImpl::kNaive, in);
    for (MsDeformAttnImpl impl : kImpls) {
      SCOPED_TRACE(ImplName(impl));
      const at::Tensor f64 = Attend(impl, To(in, torch::kCUDA, torch::kDouble));
      EXPECT_EQ(f64.scalar_type(), at::kDouble);
      ExpectMatches(naive, f64, "float64", 1e-10);
      const at::Tensor f32 = Attend(impl, To(in, torch::kCUDA, torch::kFloat));
      EXPECT_EQ(f32.scalar_type(), at::kFloat);
      ExpectMatches(naive, f32, "float32");
    }
  }
}

TEST_F(CudaTest, GradientsMatchTheFusedCpuBackward) {
  for (size_t i = 0; i < Cases().size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Case& c = Cases()[i];
    const Inputs in = MakeInputs(c, 200 + i);
    const at::Tensor go = torch::randn({c.bv, c.nq, c.hh * c.cd}, torch::kDouble);
    const Grads expected = Gradients(MsDeformAttnImpl::kFused, in, go);
    // kNaive has no autograd on the CPU; on CUDA it is the kernel, so its gradients are kFused's.
    for (MsDeformAttnImpl impl : kImpls) {
      SCOPED_TRACE(ImplName(impl));
      const Grads got = Gradients(impl, To(in, torch::kCUDA, torch::kDouble), Cuda(go));
      for (const at::Tensor& g : {got.value, got.loc, got.attn}) {
        EXPECT_TRUE(torch::isfinite(g).all().item<bool>());
      }
      ExpectMatches(expected.value, got.value, "grad value", 1e-10);
      ExpectMatches(expected.loc, got.loc, "grad sampling_locations", 1e-10);
      ExpectMatches(expected.attn, got.attn, "grad attention_weights", 1e-10);
    }
  }
}

// A point outside the image, huge or non-finite contributes nothing and gets zero gradients.
TEST_F(CudaTest, SpecialLocationsContributeExactZeros) {
  const int64_t nq = static_cast<int64_t>(SpecialLocations().size());
  std::vector<double> uv;
  for (const auto& [u, v] : SpecialLocations()) uv.insert(uv.end(), {u, v});
  Inputs in;
  in.shapes = {{4, 4}, {2, 2}};
  torch::manual_seed(300);
  in.value = torch::randn({1, 20, 1, 3}, torch::kDouble).to(torch::kCUDA);
  // Each query samples its location on both levels.
  in.loc = torch::tensor(uv, torch::kDouble).view({1, nq, 1, 1, 1, 2}).expand({1, nq, 1, 2, 1, 2}).contiguous();
  in.loc = in.loc.to(torch::kCUDA);
  in.attn = torch::ones({1, nq, 1, 2, 1}, torch::kDouble).to(torch::kCUDA);
  for (MsDeformAttnImpl impl : kImpls) {
    SCOPED_TRACE(ImplName(impl));
    EXPECT_EQ(gpu_testing::MaxAbs(Attend(impl, in)), 0.0);
    const Grads g = Gradients(impl, in, torch::ones({1, nq, 3}, torch::kDouble).to(torch::kCUDA));
    for (const at::Tensor& t : {g.value, g.loc, g.attn}) {
      EXPECT_TRUE(torch::isfinite(t).all().item<bool>());
      EXPECT_EQ(gpu_testing::MaxAbs(t), 0.0);
    }
  }
}

TEST_F(CudaTest, TensorLevelTableOnTheGpu) {
  const Inputs in = To(MakeInputs(Cases()[2], 400), torch::kCUDA, torch::kDouble);
  const at::Tensor shapes = torch::tensor({5, 7, 3, 3, 1, 2}, torch::kLong).view({3, 2}).to(torch::kCUDA);
  const at::Tensor starts = torch::tensor({0, 35, 44}, torch::kLong).to(torch::kCUDA);
  const at::Tensor table = MsDeformAttn(in.value, shapes, starts, in.loc, in.attn);
  ExpectMatches(Attend(MsDeformAttnImpl::kNaive, To(in, torch::kCPU, torch::kDouble)), table, "tensor form", 1e-10);
}

// Mixed devices are refused by name, whichever tensor is on the host.
TEST_F(CudaTest, TensorsOnTwoDevicesAreRefused) {
  const Inputs in = MakeInputs(Cases()[1], 500);
  const Inputs on_gpu = To(in, torch::kCUDA, torch::kDouble);
  for (MsDeformAttnImpl impl : kImpls) {
    SCOPED_TRACE(ImplName(impl));
    MsDeformAttnOptions o;
    o.impl = impl;
    try {
      MsDeformAttn(on_gpu.value, in.shapes, {}, in.loc, on_gpu.attn, o);
      ADD_FAILURE() << "no error for sampling_locations on the host";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find("sampling_locations is on cpu but value is on cuda:0"), std::string::npos)
          << e.what();
    }
    try {
      MsDeformAttn(in.value, in.shapes, {}, on_gpu.loc, on_gpu.attn, o);
      ADD_FAILURE() << "no error for value on the host";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find("sampling_locations is on cuda:0 but value is on cpu"), std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
}  // namespace tbp::model
