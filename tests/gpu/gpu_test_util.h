// What the GPU suites share: a fixture that insists on a CUDA device and turns TF32 off (so a
// CUDA matmul or convolution rounds as float32 does on the CPU), one module built twice with
// the same state (one kept on the CPU, one moved to the GPU), and the comparison every check
// uses. Its own header because both GPU test files build on it.
//
// These suites are built only in the CUDA configuration and run only on a machine with a GPU:
// without one the fixture fails (it never skips), so a GPU job that lost its device says so.
#pragma once

#include <ATen/Context.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <utility>

namespace tbp::gpu_testing {

class CudaTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(torch::cuda::is_available()) << "the GPU suites need a visible CUDA device";
    at::globalContext().setAllowTF32CuBLAS(false);
    at::globalContext().setAllowTF32CuDNN(false);
  }
};

inline double MaxAbs(const at::Tensor& t) { return t.to(at::kCPU, at::kDouble).abs().max().item<double>(); }

// `cuda` is on a CUDA device, has cpu's shape, and differs from it by at most
// relative * max|cpu| everywhere; cpu must not be all zero (the check would see nothing).
inline void ExpectMatches(const at::Tensor& cpu, const at::Tensor& cuda, const std::string& what,
                          double relative = 1e-4) {
  SCOPED_TRACE(what);
  ASSERT_TRUE(cpu.defined() && cuda.defined());
  ASSERT_TRUE(cuda.is_cuda()) << "the GPU result is on " << cuda.device();
  ASSERT_EQ(cpu.sizes(), cuda.sizes());
  const at::Tensor expected = cpu.to(at::kDouble), got = cuda.to(at::kCPU, at::kDouble);
  const double scale = expected.abs().max().item<double>();
  EXPECT_GT(scale, 0.0);
  const double diff = (got - expected).abs().max().item<double>();
  EXPECT_LE(diff, relative * scale) << "max |cuda - cpu| " << diff << " against max |cpu| " << scale;
}

// Every parameter and buffer of `to` takes the value of its namesake in `from`.
inline void CopyState(const torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard no_grad;
  const auto parameters = from.named_parameters(/*recurse=*/true);
  const auto buffers = from.named_buffers(/*recurse=*/true);
  for (auto& p : to.named_parameters(/*recurse=*/true)) p.value().copy_(parameters[p.key()]);
  for (auto& b : to.named_buffers(/*recurse=*/true)) b.value().copy_(buffers[b.key()]);
}

// Moves every parameter off its initial value: zero-initialised offsets, attention weights,
// queries and residual gains would otherwise hide how they are read.
inline void Perturb(torch::nn::Module& module, double scale = 0.05) {
  torch::NoGradGuard no_grad;
  for (auto& p : module.parameters()) p.add_(torch::randn_like(p) * scale);
}

// The module `make()` builds, seeded and perturbed, twice: first on the CPU, second an equal
// copy moved to the GPU (a model part's module lives on the run's device after Open); both in
// eval mode. A dtype other than float32 converts every parameter and buffer (Module::to), so
// it is for modules without integer buffers (no BatchNorm).
template <typename Holder, typename Make>
std::pair<Holder, Holder> CpuAndCuda(const Make& make, uint64_t seed, at::ScalarType dtype = at::kFloat) {
  torch::manual_seed(seed);
  Holder cpu = make();
  Perturb(*cpu);
  Holder cuda = make();
  CopyState(*cpu, *cuda);
  if (dtype != at::kFloat) {
    cpu->to(dtype);
    cuda->to(dtype);
  }
  cuda->to(torch::kCUDA);
  cpu->eval();
  cuda->eval();
  return {cpu, cuda};
}

inline at::Tensor Cuda(const at::Tensor& t) { return t.to(torch::kCUDA); }

}  // namespace tbp::gpu_testing
