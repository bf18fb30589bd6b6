// Adapters from LibTorch modules to the kernels of dense.h and vector_kernels.h, for the
// inference paths that compute a module's function on plain buffers. They read the module's
// current parameters (contiguous float32 on the CPU, kept alive while the adapter lives; other
// dtypes or devices throw c10::Error), so nothing goes stale when a checkpoint is loaded or an
// optimiser steps.
#pragma once

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <atomic>
#include <cstdint>

#include "model/kernels/dense.h"

namespace tbp::kernels {

// An nn::Linear: y rows = act(x rows . W^T + b) (+ y rows when accumulate).
struct DenseWeights {
  explicit DenseWeights(const torch::nn::LinearImpl& linear);
  void Apply(const float* x, int64_t rows, int64_t x_stride, float* y, int64_t y_stride,
             Activation activation = Activation::kNone, bool accumulate = false) const;

  at::Tensor weight, bias;  // bias undefined when the layer has none
  int64_t in = 0, out = 0;
};

// An nn::LayerNorm over the last dimension, in place on rows of `dim` contiguous floats.
struct LayerNormWeights {
  explicit LayerNormWeights(const torch::nn::LayerNormImpl& norm);
  void Apply(float* x, int64_t rows) const;

  at::Tensor gamma, beta;
  int64_t dim = 0;
  float eps = 1e-5f;
};

// Calls body(item, worker) for every item in [0, items), handing items out one at a time to
// `workers` LibTorch intra-op threads (so uneven items balance); worker in [0, workers) indexes
// the calling thread's scratch. Inside another parallel region it runs everything on the caller.
template <typename Body>
void ForEachItem(int64_t items, int64_t workers, const Body& body) {
  std::atomic<int64_t> next{0};
  at::parallel_for(0, workers, 1, [&](int64_t begin, int64_t end) {
    for (int64_t worker = begin; worker < end; ++worker) {
      for (int64_t item; (item = next.fetch_add(1)) < items;) body(item, worker);
    }
  });
}

}  // namespace tbp::kernels
