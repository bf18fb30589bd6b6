#include "model/kernels/module_kernels.h"

#include "model/kernels/vector_kernels.h"

namespace tbp::kernels {
namespace {

at::Tensor Float32(const at::Tensor& t, const char* what) {
  TORCH_CHECK(t.scalar_type() == at::kFloat, "inference kernels: ", what, " must be float32, got ", t.scalar_type());
  // The kernels dereference data_ptr on the host: a GPU module must take its LibTorch forward.
  TORCH_CHECK(t.is_cpu(), "inference kernels: ", what, " must be on the CPU, got one on ", t.device());
  return t.contiguous();
}

}  // namespace

DenseWeights::DenseWeights(const torch::nn::LinearImpl& linear)
    : weight(Float32(linear.weight, "a Linear's weight")),
      bias(linear.bias.defined() ? Float32(linear.bias, "a Linear's bias") : at::Tensor()),
      in(linear.weight.size(1)),
      out(linear.weight.size(0)) {}

void DenseWeights::Apply(const float* x, int64_t rows, int64_t x_stride, float* y, int64_t y_stride,
                         Activation activation, bool accumulate) const {
  Dense(x, rows, in, x_stride, weight.data_ptr<float>(), bias.defined() ? bias.data_ptr<float>() : nullptr, out, y,
        y_stride, activation, accumulate);
}

LayerNormWeights::LayerNormWeights(const torch::nn::LayerNormImpl& norm)
    : gamma(Float32(norm.weight, "a LayerNorm's weight")),
      beta(Float32(norm.bias, "a LayerNorm's bias")),
      dim(norm.weight.numel()),
      eps(static_cast<float>(norm.options.eps())) {
  TORCH_CHECK(norm.options.normalized_shape().size() == 1, "inference kernels: LayerNorm over the last dimension only");
}

void LayerNormWeights::Apply(float* x, int64_t rows) const {
  LayerNormRows(x, dim, rows, dim, gamma.data_ptr<float>(), beta.data_ptr<float>(), eps, x, dim);
}

}  // namespace tbp::kernels
