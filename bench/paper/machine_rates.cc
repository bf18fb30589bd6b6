#include "bench/paper/machine_rates.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>

#include "core/blas_threads.h"
#include "model/kernels/dense.h"
#include "model/kernels/module_kernels.h"

namespace tbp::bench {
namespace {

// Seconds per call of fn: one warm-up call, then calls until min_seconds have passed.
template <typename Fn>
double SecondsPerCall(const Fn& fn, double min_seconds = 0.5) {
  fn();
  int calls = 0;
  const auto start = std::chrono::steady_clock::now();
  double elapsed = 0;
  while (elapsed < min_seconds || calls < 2) {
    fn();
    ++calls;
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return elapsed / calls;
}

}  // namespace

double MatmulRate::best() const { return std::max({blas_whole, blas_chunks, onednn_whole, onednn_chunks}); }

std::vector<MatmulRate> MeasureMatmuls(const std::vector<MatmulShape>& shapes, int threads, int64_t chunk) {
  at::set_num_threads(threads);
  std::vector<MatmulRate> rates;
  for (const MatmulShape& s : shapes) {
    torch::manual_seed(0);
    const at::Tensor x = torch::randn({s.rows, s.in}), w = torch::randn({s.out, s.in}), b = torch::randn({s.out});
    at::Tensor y = torch::empty({s.rows, s.out});  // reused: no page faults inside the timing
    const double gflop = 2.0 * s.rows * s.in * s.out / 1e9;
    const int64_t chunks = (s.rows + chunk - 1) / chunk;
    MatmulRate r;
    r.shape = s;
    // The BLAS: its own pool of `threads` on one call, then one thread per chunk.
    SetBlasThreads(threads);
    r.blas_whole = gflop / SecondsPerCall([&] { at::addmm_out(y, b, x, w.t()); });
    SetBlasThreads(1);
    r.blas_chunks = gflop / SecondsPerCall([&] {
                      kernels::ForEachItem(chunks, threads, [&](int64_t c, int64_t) {
                        const int64_t n = std::min(chunk, s.rows - c * chunk);
                        at::Tensor out = y.narrow(0, c * chunk, n);
                        at::addmm_out(out, b, x.narrow(0, c * chunk, n), w.t());
                      });
                    });
    r.onednn_whole = gflop / SecondsPerCall([&] {
                       kernels::Dense(x.data_ptr<float>(), s.rows, s.in, s.in, w.data_ptr<float>(), b.data_ptr<float>(),
                                      s.out, y.data_ptr<float>(), s.out);
                     });
    r.onednn_chunks = gflop / SecondsPerCall([&] {
                        kernels::ForEachItem(chunks, threads, [&](int64_t c, int64_t) {
                          const int64_t n = std::min(chunk, s.rows - c * chunk);
                          kernels::Dense(x.data_ptr<float>() + c * chunk * s.in, n, s.in, s.in, w.data_ptr<float>(),
                                         b.data_ptr<float>(), s.out, y.data_ptr<float>() + c * chunk * s.out, s.out);
                        });
                      });
    rates.push_back(r);
  }
  return rates;
}

double WeightedBest(const std::vector<MatmulRate>& rates) {
  double flop = 0, seconds = 0;
  for (const MatmulRate& r : rates) {
    const double f = 2.0 * r.shape.rows * r.shape.in * r.shape.out / 1e9;
    flop += f;
    seconds += f / r.best();
  }
  return seconds > 0 ? flop / seconds : 0;
}

double MeasureConv(const ConvShape& s, int threads) {
  at::set_num_threads(threads);
  torch::manual_seed(0);
  const at::Tensor x = torch::randn({s.batch, s.in_channels, s.height, s.width});
  const at::Tensor w = torch::randn({s.out_channels, s.in_channels, s.kernel, s.kernel}) * 0.05;
  c10::InferenceMode inference;
  const int64_t ho = (s.height + 2 * (s.kernel / 2) - s.kernel) / s.stride + 1;
  const int64_t wo = (s.width + 2 * (s.kernel / 2) - s.kernel) / s.stride + 1;
  const double gflop = 2.0 * s.batch * s.out_channels * ho * wo * s.in_channels * s.kernel * s.kernel / 1e9;
  return gflop / SecondsPerCall([&] { at::conv2d(x, w, {}, s.stride, s.kernel / 2); });
}

}  // namespace tbp::bench
