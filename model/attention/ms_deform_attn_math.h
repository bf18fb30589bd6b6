// The per-sample arithmetic of multi-scale deformable attention (deformable_attention.h's
// contract): clamping a location, its bilinear footprint, the forward sum of one (query, head)
// and the backward of one sample, plus the bodies of the CUDA kernels' threads built on them.
//
// Its own unit because three users under two compilers share it: the CPU kernel
// (ms_deform_attn_fused.cc, g++), the CUDA kernels (ms_deform_attn_cuda.cu, nvcc) and the CPU
// test that runs the CUDA threads' bodies one index at a time against the reference
// (tests/attention/ms_deform_attn_math_test.cc). So: no LibTorch, no CUDA headers, and no std::
// function the device lacks; everything is TBP_HOST_DEVICE.
//
// Layout (all row-major, contiguous): value [B, S, H, D] with S = Σ_l h_l·w_l, pixel k of level l
// at row start_l + y·w_l + x; loc [B, Q, H, L, P, 2] (u along the width, v along the height,
// 0 and 1 the outer image edges); attn [B, Q, H, L, P]; out [B, Q, H·D].
#pragma once

#include <math.h>  // ::floor and ::floorf: declared for the host here, built into nvcc for the device

#include <cstdint>

#include "model/kernels/vector_kernels.h"

#ifndef TBP_HOST_DEVICE
#if defined(__CUDACC__)
#define TBP_HOST_DEVICE __host__ __device__
#else
#define TBP_HOST_DEVICE
#endif
#endif

namespace tbp::model::ms_deform_math {

TBP_HOST_DEVICE inline float Floor(float x) { return ::floorf(x); }
TBP_HOST_DEVICE inline double Floor(double x) { return ::floor(x); }

// Clamp that maps NaN to the low end (outside the image, zero contribution) and reports
// whether the input was inside the range: torch.clamp passes the gradient only there. ±inf land
// on the ends by the comparisons alone, so no isfinite is needed.
template <typename T>
TBP_HOST_DEVICE inline T ClampLoc(T x, bool* in_range) {
  const T lo = static_cast<T>(kernels::kSampleClampMin), hi = static_cast<T>(kernels::kSampleClampMax);
  *in_range = x >= lo && x <= hi;  // false for NaN
  if (*in_range) return x;
  return x > hi ? hi : lo;
}

// One sample's bilinear footprint: the top-left corner and fractional offsets. Corners
// outside [0,w)×[0,h) are skipped by the callers, which is the zero padding.
template <typename T>
struct Footprint {
  int64_t x0, y0;
  T fx, fy;
};

// Pixel coordinate = u·w − 0.5 (grid_sample with align_corners = false).
template <typename T>
TBP_HOST_DEVICE inline Footprint<T> MakeFootprint(T u, T v, int64_t w, int64_t h) {
  const T x = u * static_cast<T>(w) - T(0.5);
  const T y = v * static_cast<T>(h) - T(0.5);
  const T xf = Floor(x), yf = Floor(y);
  return {static_cast<int64_t>(xf), static_cast<int64_t>(yf), x - xf, y - yf};
}

// One feature level: its height, width and first row in value's S axis.
struct Level {
  int64_t height, width, start;
};

// The level table travels by value in the kernels' arguments (no device copy, no sync), so it
// has a fixed capacity; BEVFormer-style models use 4 levels.
inline constexpr int64_t kMaxLevels = 16;
struct LevelTable {
  int64_t count;
  Level level[kMaxLevels];
};

// The table of `levels` (h, w) pairs stored flat (h0, w0, h1, w1, ...): each level's first row
// is the pixel count of the levels before it. The caller keeps levels <= kMaxLevels.
inline LevelTable MakeLevelTable(const int64_t* flat_hw, int64_t levels) {
  LevelTable table{};
  table.count = levels;
  int64_t start = 0;
  for (int64_t l = 0; l < levels; ++l) {
    const int64_t h = flat_hw[2 * l], w = flat_hw[2 * l + 1];
    table.level[l] = {h, w, start};
    start += h * w;
  }
  return table;
}

struct Dims {
  int64_t batch, num_value, heads, channels, num_query, points;  // B, S, H, D, Q, P
};

// out[c] += Σ_{l,p} attn[l·P + p] · bilinear(level l, channel c, at loc[l·P + p]) for c < channels.
// value_head is value[b, 0, h, c0]: pixel row k of the whole map is at value_head + k·pixel_stride.
// loc and attn point at this (b, q, h)'s L·P pairs and weights. Zero weights are skipped (masked
// samples are common), as in every CPU path; the order of the additions is the CPU kernel's.
template <typename T>
TBP_HOST_DEVICE inline void AccumulateQueryHead(const LevelTable& levels, int64_t points, const T* value_head,
                                                int64_t pixel_stride, int64_t channels, const T* loc, const T* attn,
                                                T* out) {
  for (int64_t l = 0; l < levels.count; ++l) {
    const Level& lv = levels.level[l];
    const T* value_level = value_head + lv.start * pixel_stride;
    for (int64_t p = 0; p < points; ++p) {
      const int64_t i = l * points + p;
      const T weight = attn[i];
      if (weight == T(0)) continue;
      bool in_range;  // the forward ignores it: a clamped point is outside the image anyway
      const T u = ClampLoc(loc[2 * i], &in_range);
      const T v = ClampLoc(loc[2 * i + 1], &in_range);
      const Footprint<T> f = MakeFootprint(u, v, lv.width, lv.height);
      for (int dy = 0; dy < 2; ++dy) {
        const int64_t yi = f.y0 + dy;
        if (yi < 0 || yi >= lv.height) continue;
        const T wy = dy ? f.fy : T(1) - f.fy;
        for (int dx = 0; dx < 2; ++dx) {
          const int64_t xi = f.x0 + dx;
          if (xi < 0 || xi >= lv.width) continue;
          const T wgt = weight * wy * (dx ? f.fx : T(1) - f.fx);
          const T* vp = value_level + (yi * lv.width + xi) * pixel_stride;
          for (int64_t c = 0; c < channels; ++c) out[c] += wgt * vp[c];
        }
      }
    }
  }
}

// The gradients of one sample that are its own: wrt its location (u, v) and its weight.
template <typename T>
struct SampleGrad {
  T u, v, weight;
};

// Backward of one sample of level `lv`: value_level / grad_value_level are value[b, start_l, h, 0]
// and the same place in grad_value; grad_out is grad_out[b, q, h·D]. grad wrt value goes through
// add(address, amount) (an atomicAdd on the device, a plain += on the CPU); the rest is returned.
// A clamped coordinate gets zero gradient (torch.clamp). The weight is not skipped when zero:
// its own gradient is the sample, whatever the weight.
template <typename T, typename AddFn>
TBP_HOST_DEVICE inline SampleGrad<T> BackwardSample(const Level& lv, const T* value_level, T* grad_value_level,
                                                    int64_t pixel_stride, int64_t channels, const T* grad_out, T raw_u,
                                                    T raw_v, T weight, AddFn add) {
  bool u_ok, v_ok;
  const T u = ClampLoc(raw_u, &u_ok);
  const T v = ClampLoc(raw_v, &v_ok);
  const Footprint<T> f = MakeFootprint(u, v, lv.width, lv.height);
  T sampled_dot = 0, gx = 0, gy = 0;  // <grad_out, sample>, and its derivatives along x and y
  for (int dy = 0; dy < 2; ++dy) {
    const int64_t yi = f.y0 + dy;
    if (yi < 0 || yi >= lv.height) continue;
    const T wy = dy ? f.fy : T(1) - f.fy;
    const T dwy = dy ? T(1) : T(-1);
    for (int dx = 0; dx < 2; ++dx) {
      const int64_t xi = f.x0 + dx;
      if (xi < 0 || xi >= lv.width) continue;
      const T wx = dx ? f.fx : T(1) - f.fx;
      const T dwx = dx ? T(1) : T(-1);
      const int64_t k = (yi * lv.width + xi) * pixel_stride;
      const T* vp = value_level + k;
      T* gvp = grad_value_level + k;
      const T scale = weight * wx * wy;
      T dot = 0;
      for (int64_t c = 0; c < channels; ++c) {
        dot += grad_out[c] * vp[c];
        add(gvp + c, scale * grad_out[c]);
      }
      sampled_dot += wx * wy * dot;
      gx += dwx * wy * dot;
      gy += wx * dwy * dot;
    }
  }
  // Chain rule through x = u·w − 0.5 (and y = v·h − 0.5), zero where clamped.
  return {u_ok ? weight * gx * static_cast<T>(lv.width) : T(0), v_ok ? weight * gy * static_cast<T>(lv.height) : T(0),
          sampled_dot};
}

// ---- The CUDA threads' bodies, one index each (the CPU test loops them over every index). ----

template <typename T>
struct ForwardArgs {
  Dims dims;
  LevelTable levels;
  const T* value;
  const T* loc;
  const T* attn;
  T* out;  // every element written (no zeroing needed)
};

// One thread per output element (b, q, h, c), c fastest: the threads of a warp read neighbouring
// channels of the same pixel, so the value loads coalesce. Each recomputes the footprints of its
// L·P samples, arithmetic that is cheap next to those loads.
TBP_HOST_DEVICE inline int64_t ForwardThreadCount(const Dims& d) {
  return d.batch * d.num_query * d.heads * d.channels;
}

template <typename T>
TBP_HOST_DEVICE inline void ForwardOutputElement(const ForwardArgs<T>& a, int64_t index) {
  const Dims& d = a.dims;
  const int64_t c = index % d.channels;
  const int64_t bqh = index / d.channels;  // (b·Q + q)·H + h
  const int64_t h = bqh % d.heads;
  const int64_t b = bqh / (d.heads * d.num_query);
  const int64_t samples = a.levels.count * d.points;
  const int64_t pixel_stride = d.heads * d.channels;
  const T* value_head = a.value + b * d.num_value * pixel_stride + h * d.channels + c;
  T sum = 0;
  AccumulateQueryHead(a.levels, d.points, value_head, pixel_stride, int64_t{1}, a.loc + bqh * samples * 2,
                      a.attn + bqh * samples, &sum);
  a.out[index] = sum;  // out[b, q, h·D + c] is element `index` of [B, Q, H, D]
}

template <typename T>
struct BackwardArgs {
  Dims dims;
  LevelTable levels;
  const T* value;
  const T* loc;
  const T* attn;
  const T* grad_out;
  T* grad_value;  // accumulated into: the caller zeroes it
  T* grad_loc;    // every element written
  T* grad_attn;   // every element written
};

// One thread per sample (b, q, h, l, p): it alone writes that sample's location and weight
// gradients (a fixed-order channel loop, no atomics), and it scatters into grad_value.
TBP_HOST_DEVICE inline int64_t BackwardThreadCount(const Dims& d, const LevelTable& levels) {
  return d.batch * d.num_query * d.heads * levels.count * d.points;
}

template <typename T, typename AddFn>
TBP_HOST_DEVICE inline void BackwardOneSample(const BackwardArgs<T>& a, int64_t index, AddFn add) {
  const Dims& d = a.dims;
  const int64_t l = (index / d.points) % a.levels.count;
  const int64_t bqh = index / (d.points * a.levels.count);  // (b·Q + q)·H + h
  const int64_t h = bqh % d.heads;
  const int64_t b = bqh / (d.heads * d.num_query);
  const Level& lv = a.levels.level[l];
  const int64_t pixel_stride = d.heads * d.channels;
  const int64_t value_offset = (b * d.num_value + lv.start) * pixel_stride + h * d.channels;
  const SampleGrad<T> g =
      BackwardSample(lv, a.value + value_offset, a.grad_value + value_offset, pixel_stride, d.channels,
                     a.grad_out + bqh * d.channels, a.loc[2 * index], a.loc[2 * index + 1], a.attn[index], add);
  a.grad_loc[2 * index] = g.u;
  a.grad_loc[2 * index + 1] = g.v;
  a.grad_attn[index] = g.weight;
}

}  // namespace tbp::model::ms_deform_math
