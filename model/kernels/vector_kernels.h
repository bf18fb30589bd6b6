// Vectorised CPU kernels on plain float buffers, for the inference paths of the model (no
// autograd, no LibTorch): row-wise LayerNorm, grouped softmax, deformable bilinear sampling and
// attention inside one small window.
//
//   ISA      Each entry point is compiled three times (AVX-512, AVX2 + FMA, baseline x86-64) and
//            the loader picks the best the CPU has (GCC target_clones), so one binary runs
//            everywhere and uses the wide units where they exist.
//   Numerics float32 throughout. exp is a polynomial (|relative error| < 2e-7 over the range a
//            softmax meets), so results equal LibTorch's to float rounding, not bit for bit;
//            callers test against their LibTorch reference within a tolerance.
//   Threads  None of these start threads: callers split rows or queries over theirs.
#pragma once

#include <cstdint>

namespace tbp::kernels {

// Normalised sampling locations are clamped to [kSampleClampMin, kSampleClampMax] (NaN to the
// low end) before sampling: a clamped point is always outside the map, and pixel arithmetic
// stays far from overflow. MsDeformAttn's every implementation uses the same range.
inline constexpr float kSampleClampMin = -2.0f, kSampleClampMax = 3.0f;

// The logit of a forbidden key pair in window attention: exp of it minus any real logit is
// exactly 0 in float, and a row that is all forbidden stays finite (uniform).
inline constexpr float kForbiddenLogit = -1e9f;

// out[r, :] = (x[r, :] - mean_r) / sqrt(var_r + eps) * gamma + beta for `rows` rows of `dim`
// floats (biased variance, as torch.nn.LayerNorm). x and out may be the same buffer.
void LayerNormRows(const float* x, int64_t x_stride, int64_t rows, int64_t dim, const float* gamma, const float* beta,
                   float eps, float* out, int64_t out_stride);

// In place: each of `groups` consecutive groups of n floats becomes softmax(group) * scale.
void SoftmaxGroups(float* x, int64_t groups, int64_t n, float scale);

// One feature level of a deformable-attention value map: pixel (y, x) of head h starts at
// data + (y * width + x) * pixel_stride + h * channels.
struct SampleLevel {
  const float* data;
  int64_t height, width;
};

// For each of `queries` queries q:
//   out[q, h * channels + c] += sum over levels l and points p of
//       weight[q, h, l, p] * bilinear(level l, head h, channel c, at loc[q, h, l, p])
// loc holds normalised (u, v) pairs (u along the width; 0 and 1 are the outer edges, as
// grid_sample with align_corners = false), clamped as kSampleClampMin/Max say first; samples
// outside the map read zeros. loc rows are loc_stride floats apart, weight rows weight_stride,
// out rows out_stride. Zero weights are skipped.
void DeformableSample(const SampleLevel* levels, int64_t num_levels, int64_t heads, int64_t points, int64_t channels,
                      int64_t pixel_stride, int64_t queries, const float* loc, int64_t loc_stride, const float* weight,
                      int64_t weight_stride, float* out, int64_t out_stride);

// Attention of one head inside one window of n tokens:
//   logits[i, j] = sum_d (q[i, d] * scale) * k[j, d] + bias[i * n + j]   (bias may be null)
//   forbidden pairs (allowed[i * n + j] == 0; allowed may be null) get logit -1e9
//   out[i, :] = sum_j softmax_j(logits[i, :]) * v[j, :]
// q, k, v and out rows are their strides apart; head_dim floats per row. The caller keeps
// n <= kWindowMaxTokens and head_dim <= kWindowMaxHeadDim (the kernel's stack buffers).
inline constexpr int64_t kWindowMaxTokens = 64;
inline constexpr int64_t kWindowMaxHeadDim = 256;
void WindowAttentionHead(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride, int64_t n,
                         int64_t head_dim, float scale, const float* bias, const uint8_t* allowed, float* out,
                         int64_t out_stride);

}  // namespace tbp::kernels
