// Dense (dense.h) in the CUDA configuration, on LibTorch's own CPU matmul.
//
// Why not oneDNN here: the torch 2.11 wheel carries oneDNN 3 inside libtorch_cpu.so and exports
// the weak template instances oneDNN is made of (for one, the call_once lambdas that build the
// JIT gemm kernels). Debian's libdnnl.so.2 exports the same names, so in one process each
// library's calls land in whichever copy the loader saw first, and the other's gemm kernels are
// never built: its matmuls fail with "could not execute a primitive" (Debian's oneDNN when torch
// loads first, LibTorch's mkldnn operators the other way round). No load order keeps both, so
// this configuration does not load Debian's oneDNN at all; the wheel's matmul (MKL's sgemm)
// writes into the caller's buffer through tensors that view it.
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include "model/kernels/dense.h"
#include "model/kernels/dense_shape.h"

namespace tbp::kernels {
namespace {

void ApplyInPlace(at::Tensor& values, Activation activation) {
  if (activation == Activation::kRelu) values.relu_();
  if (activation == Activation::kGeluErf) at::gelu_(values, "none");
}

}  // namespace

void Dense(const float* in, int64_t rows, int64_t in_features, int64_t in_stride, const float* weight,
           const float* bias, int64_t out_features, float* out, int64_t out_stride, Activation activation,
           bool accumulate) {
  if (rows <= 0) return;
  CheckDenseShape(rows, in_features, in_stride, out_features, out_stride);
  c10::InferenceMode inference;  // views of caller memory: no autograd, no version counters
  const auto options = at::TensorOptions().dtype(at::kFloat);
  // The buffers are only read through x, w and b; from_blob takes non-const pointers.
  const at::Tensor x = at::from_blob(const_cast<float*>(in), {rows, in_features}, {in_stride, 1}, options);
  const at::Tensor w = at::from_blob(const_cast<float*>(weight), {out_features, in_features}, options);
  at::Tensor y = at::from_blob(out, {rows, out_features}, {out_stride, 1}, options);
  if (accumulate) {
    at::Tensor product = bias != nullptr
                             ? at::addmm(at::from_blob(const_cast<float*>(bias), {out_features}, options), x, w.t())
                             : at::mm(x, w.t());
    ApplyInPlace(product, activation);
    y.add_(product);
    return;
  }
  if (bias != nullptr) {
    at::addmm_out(y, at::from_blob(const_cast<float*>(bias), {out_features}, options), x, w.t());
  } else {
    at::mm_out(y, x, w.t());
  }
  ApplyInPlace(y, activation);
}

}  // namespace tbp::kernels
