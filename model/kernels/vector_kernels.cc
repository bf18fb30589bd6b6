// The kernels of vector_kernels.h. Built with -O3 and FMA contraction (model/kernels/
// CMakeLists.txt); every entry point is cloned per ISA by TBP_VECTOR_CLONES, and the helpers are
// always inlined into the clones so that they are compiled for the clone's ISA too.
#include "model/kernels/vector_kernels.h"

#include <algorithm>
#include <cmath>

#define TBP_VECTOR_CLONES __attribute__((target_clones("avx512f", "arch=haswell", "default")))
#define TBP_INLINE inline __attribute__((always_inline))

namespace tbp::kernels {
namespace {

// An out-of-map corner reads this zero row; wider heads are sampled in blocks of its length.
constexpr int64_t kZeroRow = 1024;
alignas(64) const float kZeros[kZeroRow] = {};

constexpr float kClampMin = kSampleClampMin, kClampMax = kSampleClampMax;

// exp(x) for x <= 0 (softmax arguments after the max is subtracted): Cephes' expf polynomial
// after reducing by powers of two, written without calls or tables so that loops over it
// vectorise. Below -87.3 the true value is under float's normal range and the result is 0.
TBP_INLINE float ExpNonPositive(float x) {
  const float clamped = x < -87.3f ? -87.3f : x;
  // Round to the nearest integer by adding and removing 1.5 * 2^23 (exact for |v| < 2^22,
  // and plain arithmetic, so it vectorises where a call to floor would not).
  constexpr float kRound = 12582912.0f;
  const float n = (clamped * 1.44269504088896341f + kRound) - kRound;
  float r = clamped - n * 0.693359375f;
  r = r - n * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * (r * r) + r + 1.0f;
  const float scale = __builtin_bit_cast(float, (static_cast<int32_t>(n) + 127) << 23);
  return x < -87.3f ? 0.0f : p * scale;
}

// The reductions carry `omp simd reduction` (the build's -fopenmp honours it): without it GCC
// keeps float sums in source order, which cannot be vectorised. A NaN logit gives NaN out.
TBP_INLINE void SoftmaxInPlace(float* __restrict x, int64_t n, float scale) {
  if (n <= 0) return;
  float max = x[0];
#pragma omp simd reduction(max : max)
  for (int64_t i = 1; i < n; ++i) max = x[i] > max ? x[i] : max;
  for (int64_t i = 0; i < n; ++i) x[i] = ExpNonPositive(x[i] - max);
  float sum = 0.0f;
#pragma omp simd reduction(+ : sum)
  for (int64_t i = 0; i < n; ++i) sum += x[i];
  const float factor = scale / sum;
  for (int64_t i = 0; i < n; ++i) x[i] *= factor;
}

TBP_INLINE float ClampLocation(float x) {
  if (!(x >= kClampMin)) return kClampMin;  // NaN too
  return x > kClampMax ? kClampMax : x;
}

// The four bilinear taps at normalised (u, v) of one head's map: their row pointers and
// weights (times `weight`). An out-of-map corner gets the zero row and weight 0, so that the
// channel loops that read the taps have no branches.
TBP_INLINE void Footprint(const float* head_base, int64_t height, int64_t width, int64_t pixel_stride, float u, float v,
                          float weight, const float** p, float* w) {
  const float x = ClampLocation(u) * static_cast<float>(width) - 0.5f;
  const float y = ClampLocation(v) * static_cast<float>(height) - 0.5f;
  const float xf = std::floor(x), yf = std::floor(y);
  const int64_t x0 = static_cast<int64_t>(xf), y0 = static_cast<int64_t>(yf);
  const float fx = x - xf, fy = y - yf;
  for (int k = 0; k < 4; ++k) {
    const int64_t xi = x0 + (k & 1), yi = y0 + (k >> 1);
    const bool inside = xi >= 0 && xi < width && yi >= 0 && yi < height;
    const float wx = (k & 1) ? fx : 1.0f - fx;
    const float wy = (k >> 1) ? fy : 1.0f - fy;
    p[k] = inside ? head_base + (yi * width + xi) * pixel_stride : kZeros;
    w[k] = inside ? weight * wy * wx : 0.0f;
  }
}

// out[0..channels) += the four taps of one sample (any channel count; blocks of the zero row's
// length).
TBP_INLINE void BilinearAddAnyWidth(const float* head_base, int64_t height, int64_t width, int64_t pixel_stride,
                                    float u, float v, float weight, float* __restrict out, int64_t channels) {
  for (int64_t c0 = 0; c0 < channels; c0 += kZeroRow) {
    const float* p[4];
    float w[4];
    Footprint(head_base + c0, height, width, pixel_stride, u, v, weight, p, w);
    const int64_t n = std::min(kZeroRow, channels - c0);
#pragma omp simd
    for (int64_t c = 0; c < n; ++c) out[c0 + c] += w[0] * p[0][c] + w[1] * p[1][c] + w[2] * p[2][c] + w[3] * p[3][c];
  }
}

// Largest number of samples SampleHeadFixedWidth takes for one query's head (levels x points).
constexpr int64_t kMaxSamples = 64;

// Every sample of one query's head at a compile-time width, in two passes: the bilinear
// footprints of all samples at once (a branch-free loop over the samples, so the compiler
// vectorises the address arithmetic that would otherwise dominate), then the weighted sum of
// the taps in registers. The caller keeps levels * points <= kMaxSamples.
template <int64_t kChannels>
TBP_INLINE void SampleHeadFixedWidth(const SampleLevel* levels, int64_t num_levels, int64_t points, int64_t h,
                                     int64_t pixel_stride, const float* lq, const float* wq, float* __restrict out) {
  // The samples as structure of arrays.
  alignas(64) float u[kMaxSamples], v[kMaxSamples], a[kMaxSamples], fw[kMaxSamples], fh[kMaxSamples];
  alignas(64) int32_t iw[kMaxSamples], ih[kMaxSamples];
  const float* base[kMaxSamples];
  int64_t n = 0;
  for (int64_t l = 0; l < num_levels; ++l) {
    const SampleLevel& lv = levels[l];
    const int64_t i0 = (h * num_levels + l) * points;
    for (int64_t p = 0; p < points; ++p) {
      if (wq[i0 + p] == 0.0f) continue;
      u[n] = lq[2 * (i0 + p)];
      v[n] = lq[2 * (i0 + p) + 1];
      a[n] = wq[i0 + p];
      fw[n] = static_cast<float>(lv.width);
      fh[n] = static_cast<float>(lv.height);
      iw[n] = static_cast<int32_t>(lv.width);
      ih[n] = static_cast<int32_t>(lv.height);
      base[n] = lv.data + h * kChannels;
      ++n;
    }
  }
  // Pixel index of each corner (-1 outside the map) and its weight. Only selects, no branches:
  // the clamp sends NaN to the low end as the comparisons fail.
  alignas(64) int32_t index[4][kMaxSamples];
  alignas(64) float weight[4][kMaxSamples];
#pragma omp simd
  for (int64_t s = 0; s < n; ++s) {
    const float ul = u[s] > kClampMin ? u[s] : kClampMin, vl = v[s] > kClampMin ? v[s] : kClampMin;
    const float uc = ul < kClampMax ? ul : kClampMax, vc = vl < kClampMax ? vl : kClampMax;
    const float x = uc * fw[s] - 0.5f, y = vc * fh[s] - 0.5f;
    const float xf = std::floor(x), yf = std::floor(y);
    const int32_t x0 = static_cast<int32_t>(xf), y0 = static_cast<int32_t>(yf);
    const float fx = x - xf, fy = y - yf;
    for (int k = 0; k < 4; ++k) {
      const int32_t xi = x0 + (k & 1), yi = y0 + (k >> 1);
      const bool inside = (xi >= 0) & (xi < iw[s]) & (yi >= 0) & (yi < ih[s]);
      const float wx = (k & 1) ? fx : 1.0f - fx;
      const float wy = (k >> 1) ? fy : 1.0f - fy;
      index[k][s] = inside ? yi * iw[s] + xi : -1;
      weight[k][s] = inside ? a[s] * wy * wx : 0.0f;
    }
  }
  // GCC vector types: the loop vectoriser would keep the accumulator in memory and go scalar
  // here; explicit vectors stay in registers (16 or 8 lanes; the baseline clone splits them into
  // SSE halves). One accumulator per corner: four independent FMA chains instead of one.
  constexpr int64_t kLanes = kChannels % 16 == 0 ? 16 : 8;
  static_assert(kChannels % kLanes == 0, "SampleHeadFixedWidth: channels must be a multiple of 8");
  typedef float Vec __attribute__((vector_size(kLanes * sizeof(float)), aligned(4), may_alias));
  constexpr int64_t kVecs = kChannels / kLanes;
  Vec acc[4][kVecs];
  for (int64_t j = 0; j < kVecs; ++j) {
    acc[0][j] = *reinterpret_cast<const Vec*>(out + j * kLanes);
    acc[1][j] = acc[2][j] = acc[3][j] = Vec{};
  }
  for (int64_t s = 0; s < n; ++s) {
    for (int64_t k = 0; k < 4; ++k) {
      const float w = weight[k][s];
      const int32_t i = index[k][s];
      const Vec* p = reinterpret_cast<const Vec*>(i >= 0 ? base[s] + i * pixel_stride : kZeros);
      for (int64_t j = 0; j < kVecs; ++j) acc[k][j] += w * p[j];
    }
  }
  for (int64_t j = 0; j < kVecs; ++j) {
    *reinterpret_cast<Vec*>(out + j * kLanes) = (acc[0][j] + acc[1][j]) + (acc[2][j] + acc[3][j]);
  }
}

template <int64_t kChannels>
TBP_INLINE void DeformableSampleImpl(const SampleLevel* levels, int64_t num_levels, int64_t heads, int64_t points,
                                     int64_t channels, int64_t pixel_stride, int64_t queries, const float* loc,
                                     int64_t loc_stride, const float* weight, int64_t weight_stride, float* out,
                                     int64_t out_stride) {
  // The fixed-width path indexes pixels in 32 bits and gathers at most kMaxSamples per head.
  bool fixed_width = num_levels * points <= kMaxSamples;
  for (int64_t l = 0; l < num_levels; ++l) {
    fixed_width = fixed_width && levels[l].height * levels[l].width < (int64_t{1} << 30) && levels[l].width < (1 << 30);
  }
  for (int64_t q = 0; q < queries; ++q) {
    const float* lq = loc + q * loc_stride;
    const float* wq = weight + q * weight_stride;
    float* oq = out + q * out_stride;
    for (int64_t h = 0; h < heads; ++h) {
      if constexpr (kChannels > 0) {
        if (fixed_width) {
          SampleHeadFixedWidth<kChannels>(levels, num_levels, points, h, pixel_stride, lq, wq, oq + h * kChannels);
          continue;
        }
      }
      for (int64_t l = 0; l < num_levels; ++l) {
        const SampleLevel& lv = levels[l];
        const int64_t i0 = (h * num_levels + l) * points;
        for (int64_t p = 0; p < points; ++p) {
          const float a = wq[i0 + p];
          if (a == 0.0f) continue;
          BilinearAddAnyWidth(lv.data + h * channels, lv.height, lv.width, pixel_stride, lq[2 * (i0 + p)],
                              lq[2 * (i0 + p) + 1], a, oq + h * channels, channels);
        }
      }
    }
  }
}

template <int64_t kN>
TBP_INLINE void WindowAttentionImpl(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride,
                                    int64_t tokens, int64_t head_dim, float scale, const float* bias,
                                    const uint8_t* allowed, float* out, int64_t out_stride) {
  const int64_t n = kN > 0 ? kN : tokens;
  // Keys transposed, [head_dim, n], so each query's logits are one vector accumulation.
  alignas(64) float kt[kWindowMaxHeadDim * kWindowMaxTokens];
  for (int64_t j = 0; j < n; ++j) {
    for (int64_t d = 0; d < head_dim; ++d) kt[d * n + j] = k[j * kv_stride + d];
  }
  alignas(64) float row[kWindowMaxTokens];
  for (int64_t i = 0; i < n; ++i) {
    const float* qi = q + i * q_stride;
    for (int64_t j = 0; j < n; ++j) row[j] = 0.0f;
    for (int64_t d = 0; d < head_dim; ++d) {
      const float qd = qi[d] * scale;
      const float* kd = kt + d * n;
      for (int64_t j = 0; j < n; ++j) row[j] += qd * kd[j];
    }
    if (bias != nullptr) {
      for (int64_t j = 0; j < n; ++j) row[j] += bias[i * n + j];
    }
    if (allowed != nullptr) {
      for (int64_t j = 0; j < n; ++j) row[j] = allowed[i * n + j] ? row[j] : kForbiddenLogit;
    }
    SoftmaxInPlace(row, n, 1.0f);
    float* oi = out + i * out_stride;
    for (int64_t d = 0; d < head_dim; ++d) oi[d] = 0.0f;
    for (int64_t j = 0; j < n; ++j) {
      const float pj = row[j];
      const float* vj = v + j * kv_stride;
      for (int64_t d = 0; d < head_dim; ++d) oi[d] += pj * vj[d];
    }
  }
}

// The same for windows of 16 tokens (4 x 4, the STPT's) and a head width that is a multiple of
// 8, with explicit GCC vectors: a query's 16 logits are one 16-lane vector, its output
// head_dim / 8 eight-lane vectors, all in registers.
template <int64_t kHeadDim>
TBP_INLINE void WindowAttention16(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride,
                                  float scale, const float* bias, const uint8_t* allowed, float* out,
                                  int64_t out_stride) {
  constexpr int64_t kN = 16, kOutVecs = kHeadDim / 8;
  typedef float V16 __attribute__((vector_size(16 * sizeof(float)), aligned(4), may_alias));
  typedef float V8 __attribute__((vector_size(8 * sizeof(float)), aligned(4), may_alias));
  V16 kt[kHeadDim];  // kt[d][j] = key j's channel d
  for (int64_t d = 0; d < kHeadDim; ++d) {
    for (int64_t j = 0; j < kN; ++j) kt[d][j] = k[j * kv_stride + d];
  }
  for (int64_t i = 0; i < kN; ++i) {
    const float* qi = q + i * q_stride;
    V16 logits = {};
    for (int64_t d = 0; d < kHeadDim; ++d) logits += (qi[d] * scale) * kt[d];
    if (bias != nullptr) logits += *reinterpret_cast<const V16*>(bias + i * kN);
    alignas(64) float p[kN];
    for (int64_t j = 0; j < kN; ++j) p[j] = (allowed == nullptr || allowed[i * kN + j]) ? logits[j] : kForbiddenLogit;
    SoftmaxInPlace(p, kN, 1.0f);
    V8 acc[kOutVecs] = {};
    for (int64_t j = 0; j < kN; ++j) {
      const V8* vj = reinterpret_cast<const V8*>(v + j * kv_stride);
      for (int64_t c = 0; c < kOutVecs; ++c) acc[c] += p[j] * vj[c];
    }
    V8* oi = reinterpret_cast<V8*>(out + i * out_stride);
    for (int64_t c = 0; c < kOutVecs; ++c) oi[c] = acc[c];
  }
}

}  // namespace

TBP_VECTOR_CLONES
void LayerNormRows(const float* x, int64_t x_stride, int64_t rows, int64_t dim, const float* gamma, const float* beta,
                   float eps, float* out, int64_t out_stride) {
  const float inv_dim = 1.0f / static_cast<float>(dim);
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * x_stride;
    float* o = out + r * out_stride;
    float sum = 0.0f;
#pragma omp simd reduction(+ : sum)
    for (int64_t c = 0; c < dim; ++c) sum += xr[c];
    const float mean = sum * inv_dim;
    float sq = 0.0f;
#pragma omp simd reduction(+ : sq)
    for (int64_t c = 0; c < dim; ++c) {
      const float d = xr[c] - mean;
      sq += d * d;
    }
    const float rstd = 1.0f / std::sqrt(sq * inv_dim + eps);
    for (int64_t c = 0; c < dim; ++c) o[c] = (xr[c] - mean) * rstd * gamma[c] + beta[c];
  }
}

TBP_VECTOR_CLONES
void SoftmaxGroups(float* x, int64_t groups, int64_t n, float scale) {
  for (int64_t g = 0; g < groups; ++g) SoftmaxInPlace(x + g * n, n, scale);
}

TBP_VECTOR_CLONES
void DeformableSample(const SampleLevel* levels, int64_t num_levels, int64_t heads, int64_t points, int64_t channels,
                      int64_t pixel_stride, int64_t queries, const float* loc, int64_t loc_stride, const float* weight,
                      int64_t weight_stride, float* out, int64_t out_stride) {
  if (channels == 32) {
    DeformableSampleImpl<32>(levels, num_levels, heads, points, channels, pixel_stride, queries, loc, loc_stride,
                             weight, weight_stride, out, out_stride);
  } else if (channels == 8) {
    DeformableSampleImpl<8>(levels, num_levels, heads, points, channels, pixel_stride, queries, loc, loc_stride, weight,
                            weight_stride, out, out_stride);
  } else {
    DeformableSampleImpl<0>(levels, num_levels, heads, points, channels, pixel_stride, queries, loc, loc_stride, weight,
                            weight_stride, out, out_stride);
  }
}

TBP_VECTOR_CLONES
void WindowAttentionHead(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride, int64_t n,
                         int64_t head_dim, float scale, const float* bias, const uint8_t* allowed, float* out,
                         int64_t out_stride) {
  if (n == 16 && head_dim == 32) {
    WindowAttention16<32>(q, q_stride, k, v, kv_stride, scale, bias, allowed, out, out_stride);
  } else if (n == 16 && head_dim == 16) {
    WindowAttention16<16>(q, q_stride, k, v, kv_stride, scale, bias, allowed, out, out_stride);
  } else if (n == 16) {
    WindowAttentionImpl<16>(q, q_stride, k, v, kv_stride, n, head_dim, scale, bias, allowed, out, out_stride);
  } else {
    WindowAttentionImpl<0>(q, q_stride, k, v, kv_stride, n, head_dim, scale, bias, allowed, out, out_stride);
  }
}

}  // namespace tbp::kernels
