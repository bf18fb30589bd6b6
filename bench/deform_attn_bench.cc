// Reference (grid_sample) vs fused MsDeformAttn, forward + backward, float32, at a
// BEVFormer-like size: Bv=6, Nq=2500, Hh=8, P=8, Cd=32, L=1..4 levels of the FPN shapes.
// Prints reference_time / fused_time per L after the Google Benchmark table.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <map>

#include "model/attention/deformable_attention.h"

namespace {

using tbp::model::MsDeformAttnImpl;

const tbp::model::SpatialShapes kAllLevels = {{28, 60}, {14, 30}, {7, 15}, {4, 8}};

// Mean seconds per iteration of the last (final) run of each benchmark, for the ratio.
std::map<std::pair<int, int64_t>, double>& Timings() {
  static std::map<std::pair<int, int64_t>, double> t;
  return t;
}

void BM_DeformAttnFwdBwd(benchmark::State& state, MsDeformAttnImpl impl) {
  const int64_t levels = state.range(0);
  const int64_t bv = 6, nq = 2500, hh = 8, p = 8, cd = 32;
  const tbp::model::SpatialShapes shapes(kAllLevels.begin(), kAllLevels.begin() + levels);
  int64_t nv = 0;
  for (const auto& [h, w] : shapes) nv += h * w;
  torch::manual_seed(0);
  const auto opts = torch::TensorOptions().dtype(torch::kFloat);
  const at::Tensor value = torch::randn({bv, nv, hh, cd}, opts).requires_grad_();
  // Mostly inside the image, some outside, as projected camera points are.
  const at::Tensor loc = (torch::rand({bv, nq, hh, levels, p, 2}, opts) * 1.2 - 0.1).requires_grad_();
  const at::Tensor attn = torch::softmax(torch::randn({bv, nq, hh, levels * p}, opts), -1)
                              .view({bv, nq, hh, levels, p})
                              .detach()
                              .requires_grad_();
  const at::Tensor grad_out = torch::randn({bv, nq, hh * cd}, opts);
  tbp::model::MsDeformAttnOptions options;
  options.impl = impl;

  const auto t0 = std::chrono::steady_clock::now();
  int64_t iters = 0;
  for (auto _ : state) {
    value.mutable_grad() = at::Tensor();
    loc.mutable_grad() = at::Tensor();
    attn.mutable_grad() = at::Tensor();
    at::Tensor out = tbp::model::MsDeformAttn(value, shapes, {}, loc, attn, options);
    out.backward(grad_out);
    benchmark::DoNotOptimize(value.grad().data_ptr());
    ++iters;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (iters > 0) Timings()[{static_cast<int>(impl), levels}] = secs / iters;
}

BENCHMARK_CAPTURE(BM_DeformAttnFwdBwd, reference, MsDeformAttnImpl::kReference)
    ->DenseRange(1, 4)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK_CAPTURE(BM_DeformAttnFwdBwd, fused, MsDeformAttnImpl::kFused)
    ->DenseRange(1, 4)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("\nforward+backward speed ratio (reference / fused), %d threads:\n", at::get_num_threads());
  for (int64_t l = 1; l <= 4; ++l) {
    const auto& t = Timings();
    const auto r = t.find({static_cast<int>(MsDeformAttnImpl::kReference), l});
    const auto f = t.find({static_cast<int>(MsDeformAttnImpl::kFused), l});
    if (r == t.end() || f == t.end()) continue;  // filtered out by --benchmark_filter
    std::printf("  L=%lld: reference %.1f ms, fused %.1f ms, ratio %.2fx\n", static_cast<long long>(l), r->second * 1e3,
                f->second * 1e3, r->second / f->second);
  }
  return 0;
}
