// Linear layers on plain row-major float buffers through oneDNN's matmul (dense.cc; in the CUDA
// configuration LibTorch's CPU matmul, dense_aten.cc), for the inference paths of the model.
//
//   Dense(...)  out[r, :] = act(in[r, :] . weight^T + bias)           (accumulate = false)
//               out[r, :] = act(in[r, :] . weight^T + bias) + out[r, :] (accumulate = true: a
//               residual add fused into the multiply)
//   weight is [out_features, in_features] row-major, LibTorch's nn::Linear layout, read in
//   place at every call (no packed copy that could go stale when the weights change); bias is
//   [out_features] or null. Rows of in and out are their strides apart, so a layer can read or
//   write a column slice of a wider buffer.
//
// Why not at::linear: at the model's shapes LibTorch sends float matmuls to the system BLAS,
// whose AVX2 kernel these machines run (OPENBLAS_CORETYPE=Haswell) at about 170 GFLOP/s per
// core, and every call allocates and zero-fills a fresh output. oneDNN's matmul has AVX-512
// code (about 200 per core here) and writes into the caller's buffer.
//
// Threads: a call made inside a parallel region (OpenMP, which LibTorch's at::parallel_for and
// oneDNN share) runs on the calling thread only; outside one it uses omp_get_max_threads()
// (at::set_num_threads). Primitives are built once per shape and thread count and kept; calls
// from several threads at once are safe (each thread has its own stream and scratch memory).
// Errors: a shape that cannot be a matmul (non-positive sizes, strides below the widths) throws
// std::invalid_argument; one oneDNN rejects or fails to run throws std::runtime_error; both name
// the shape. Built against oneDNN 2.x (Debian 12's 2.6, the library Debian's LibTorch links).
#pragma once

#include <cstdint>

namespace tbp::kernels {

enum class Activation { kNone, kRelu, kGeluErf };

void Dense(const float* in, int64_t rows, int64_t in_features, int64_t in_stride, const float* weight,
           const float* bias, int64_t out_features, float* out, int64_t out_stride,
           Activation activation = Activation::kNone, bool accumulate = false);

}  // namespace tbp::kernels
