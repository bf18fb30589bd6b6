// Loop-by-loop reference ops for the heads tests: slow, obvious, and independent of
// LibTorch's convolution and interpolation kernels. Tensors are one sample, [C, X, Y].
#pragma once

#include <torch/torch.h>

#include "core/distributed/sync_batch_norm.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace tbp::model::testing {

// 'same' convolution, zero padding k/2, stride 1: out[o][i][j] = b[o] +
// sum_c,u,v w[o][c][u][v] * x[c][i+u-k/2][j+v-k/2].
inline torch::Tensor NaiveConv(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b = {}) {
  const int64_t cin = x.size(0), rows = x.size(1), cols = x.size(2);
  const int64_t cout = w.size(0), k = w.size(2), pad = k / 2;
  auto xa = x.accessor<float, 3>();
  auto wa = w.accessor<float, 4>();
  torch::Tensor out = torch::zeros({cout, rows, cols});
  auto oa = out.accessor<float, 3>();
  for (int64_t o = 0; o < cout; ++o) {
    for (int64_t i = 0; i < rows; ++i) {
      for (int64_t j = 0; j < cols; ++j) {
        double acc = b.defined() ? b[o].item<float>() : 0.0;
        for (int64_t c = 0; c < cin; ++c) {
          for (int64_t u = 0; u < k; ++u) {
            for (int64_t v = 0; v < k; ++v) {
              const int64_t r = i + u - pad, s = j + v - pad;
              if (r >= 0 && r < rows && s >= 0 && s < cols) acc += wa[o][c][u][v] * xa[c][r][s];
            }
          }
        }
        oa[o][i][j] = static_cast<float>(acc);
      }
    }
  }
  return out;
}

// BatchNorm in eval mode with its running statistics.
inline torch::Tensor NaiveBnEval(const torch::Tensor& x, const tbp::dist::SyncableBatchNormImpl& bn) {
  torch::Tensor out = x.clone();
  const double eps = bn.options.eps();
  for (int64_t c = 0; c < x.size(0); ++c) {
    const double scale = bn.weight[c].item<float>() / std::sqrt(bn.running_var[c].item<float>() + eps);
    out[c] = (x[c] - bn.running_mean[c].item<float>()) * scale + bn.bias[c].item<float>();
  }
  return out;
}

// Bilinear resize with align_corners = false (half-pixel centres, edge clamped), as
// torch's upsample_bilinear2d when given an output size.
inline torch::Tensor NaiveBilinear(const torch::Tensor& x, int64_t out_rows, int64_t out_cols) {
  const int64_t ch = x.size(0), rows = x.size(1), cols = x.size(2);
  auto xa = x.accessor<float, 3>();
  torch::Tensor out = torch::zeros({ch, out_rows, out_cols});
  auto oa = out.accessor<float, 3>();
  auto source = [](int64_t o, int64_t in, int64_t n_out, int64_t& i0, int64_t& i1, double& frac) {
    const double src = std::max(0.0, (o + 0.5) * static_cast<double>(in) / n_out - 0.5);
    i0 = std::min<int64_t>(static_cast<int64_t>(std::floor(src)), in - 1);
    i1 = std::min<int64_t>(i0 + 1, in - 1);
    frac = src - i0;
  };
  for (int64_t i = 0; i < out_rows; ++i) {
    int64_t r0, r1;
    double fr;
    source(i, rows, out_rows, r0, r1, fr);
    for (int64_t j = 0; j < out_cols; ++j) {
      int64_t s0, s1;
      double fs;
      source(j, cols, out_cols, s0, s1, fs);
      for (int64_t c = 0; c < ch; ++c) {
        oa[c][i][j] = static_cast<float>((1 - fr) * ((1 - fs) * xa[c][r0][s0] + fs * xa[c][r0][s1]) +
                                         fr * ((1 - fs) * xa[c][r1][s0] + fs * xa[c][r1][s1]));
      }
    }
  }
  return out;
}

inline bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Gives every BN affine parameter and statistic and every bias random, non-trivial values
// (variances positive, scales near 1 so a deep net stays finite); conv kernels keep their
// random init. Equality tests then cannot pass on zero-initialised weights.
inline void Randomize(torch::nn::Module& module, uint64_t seed) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(seed);
  for (auto& p : module.named_parameters()) {
    torch::Tensor& v = p.value();
    if (v.dim() != 1) continue;  // conv kernels
    if (EndsWith(p.key(), "weight")) {
      v.copy_(1 + 0.2 * torch::randn_like(v));  // BN scale
    } else {
      v.copy_(0.1 * torch::randn_like(v));  // BN or conv bias
    }
  }
  for (auto& b : module.named_buffers()) {
    if (EndsWith(b.key(), "running_var")) b.value().copy_(torch::rand_like(b.value()) + 0.5);
    if (EndsWith(b.key(), "running_mean")) b.value().copy_(0.2 * torch::randn_like(b.value()));
  }
}

}  // namespace tbp::model::testing
