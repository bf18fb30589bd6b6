// The fused CPU kernel of MsDeformAttn: one pass over the samples per query, no [.., L·P]
// temporaries, hand-written backward. Bilinear weights follow grid_sample with
// align_corners = false and zero padding exactly (pixel coordinate = u·w − 0.5), so the
// reference path is its test oracle. CPU tensors only: on CUDA tensors MsDeformAttnFused hands
// over to the CUDA kernel (ms_deform_attn_cuda.h).
#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>

#include <algorithm>
#include <vector>

#include "model/attention/deformable_attention.h"
#include "model/attention/ms_deform_attn_cuda.h"
#include "model/attention/ms_deform_attn_math.h"
#include "model/kernels/vector_kernels.h"

namespace tbp::model {
namespace {

struct Dims {
  int64_t bv, nv, hh, cd, nq, levels, np;
};

struct Levels {
  std::vector<int64_t> h, w, start;
};

Levels MakeLevels(const SpatialShapes& shapes) {
  Levels lv;
  int64_t start = 0;
  for (const auto& [h, w] : shapes) {
    lv.h.push_back(h);
    lv.w.push_back(w);
    lv.start.push_back(start);
    start += h * w;
  }
  return lv;
}

// The scalar clamp and bilinear footprint are the CUDA kernels' too (ms_deform_attn_math.h).
using ms_deform_math::ClampLoc;
using ms_deform_math::Footprint;
using ms_deform_math::MakeFootprint;

// float: the vectorised sampling kernel (model/kernels/vector_kernels.h, the same bilinear
// weights and clamping), over the queries of each batch element in the range.
void ForwardFloat(const Dims& d, const Levels& lv, const float* value, const float* loc, const float* attn,
                  float* out) {
  const int64_t samples_per_query = d.hh * d.levels * d.np;
  at::parallel_for(0, d.bv * d.nq, 32, [&](int64_t begin, int64_t end) {
    std::vector<kernels::SampleLevel> levels(d.levels);
    for (int64_t bq = begin; bq < end;) {
      const int64_t b = bq / d.nq, last = std::min(end, (b + 1) * d.nq);
      for (int64_t l = 0; l < d.levels; ++l) {
        levels[l] = {value + (b * d.nv + lv.start[l]) * d.hh * d.cd, lv.h[l], lv.w[l]};
      }
      kernels::DeformableSample(levels.data(), d.levels, d.hh, d.np, d.cd, d.hh * d.cd, last - bq,
                                loc + bq * samples_per_query * 2, samples_per_query * 2, attn + bq * samples_per_query,
                                samples_per_query, out + bq * d.hh * d.cd, d.hh * d.cd);
      bq = last;
    }
  });
}

template <typename T>
void Forward(const Dims& d, const Levels& lv, const T* value, const T* loc, const T* attn, T* out) {
  const int64_t samples_per_query = d.hh * d.levels * d.np;
  const int64_t pixel_stride = d.hh * d.cd;  // value[b, k, h, c]: next pixel k
  // Grain: a query costs Hh·L·P·4·Cd multiply-adds, so a few dozen queries amortise a task.
  at::parallel_for(0, d.bv * d.nq, 32, [&](int64_t begin, int64_t end) {
    for (int64_t bq = begin; bq < end; ++bq) {
      const int64_t b = bq / d.nq;
      const T* s = loc + bq * samples_per_query * 2;
      const T* a = attn + bq * samples_per_query;
      T* o = out + bq * pixel_stride;
      for (int64_t h = 0; h < d.hh; ++h) {
        T* oh = o + h * d.cd;
        for (int64_t l = 0; l < d.levels; ++l) {
          const int64_t lw = lv.w[l], lh = lv.h[l];
          const T* vbase = value + (b * d.nv + lv.start[l]) * pixel_stride + h * d.cd;
          for (int64_t p = 0; p < d.np; ++p) {
            const int64_t i = (h * d.levels + l) * d.np + p;
            const T weight = a[i];
            if (weight == T(0)) continue;  // masked samples are common (bev_mask)
            bool ok;
            const T u = ClampLoc(s[2 * i], &ok);
            const T v = ClampLoc(s[2 * i + 1], &ok);
            const Footprint<T> f = MakeFootprint(u, v, lw, lh);
            for (int dy = 0; dy < 2; ++dy) {
              const int64_t yi = f.y0 + dy;
              if (yi < 0 || yi >= lh) continue;
              const T wy = dy ? f.fy : T(1) - f.fy;
              for (int dx = 0; dx < 2; ++dx) {
                const int64_t xi = f.x0 + dx;
                if (xi < 0 || xi >= lw) continue;
                const T wgt = weight * wy * (dx ? f.fx : T(1) - f.fx);
                const T* vp = vbase + (yi * lw + xi) * pixel_stride;
                for (int64_t c = 0; c < d.cd; ++c) oh[c] += wgt * vp[c];
              }
            }
          }
        }
      }
    }
  });
}

// Parallel over (batch, head): every write of a task (grad_value[b, :, h, :] and the
// location/weight gradients of head h) is private to it, so the scatter-add needs no atomics
// and no per-thread buffers.
template <typename T>
void Backward(const Dims& d, const Levels& lv, const T* value, const T* loc, const T* attn, const T* grad_out,
              T* grad_value, T* grad_loc, T* grad_attn) {
  const int64_t samples_per_query = d.hh * d.levels * d.np;
  const int64_t pixel_stride = d.hh * d.cd;
  at::parallel_for(0, d.bv * d.hh, 1, [&](int64_t begin, int64_t end) {
    for (int64_t bh = begin; bh < end; ++bh) {
      const int64_t b = bh / d.hh, h = bh % d.hh;
      for (int64_t q = 0; q < d.nq; ++q) {
        const int64_t bq = b * d.nq + q;
        const T* go = grad_out + bq * pixel_stride + h * d.cd;
        for (int64_t l = 0; l < d.levels; ++l) {
          const int64_t lw = lv.w[l], lh = lv.h[l];
          const int64_t vofs = (b * d.nv + lv.start[l]) * pixel_stride + h * d.cd;
          for (int64_t p = 0; p < d.np; ++p) {
            const int64_t i = bq * samples_per_query + (h * d.levels + l) * d.np + p;
            const T weight = attn[i];
            bool u_ok, v_ok;
            const T u = ClampLoc(loc[2 * i], &u_ok);
            const T v = ClampLoc(loc[2 * i + 1], &v_ok);
            const Footprint<T> f = MakeFootprint(u, v, lw, lh);
            T sampled_dot = 0, gx = 0, gy = 0;  // <go, sample>, d<go,sample>/dx, /dy
            for (int dy = 0; dy < 2; ++dy) {
              const int64_t yi = f.y0 + dy;
              if (yi < 0 || yi >= lh) continue;
              const T wy = dy ? f.fy : T(1) - f.fy;
              const T dwy = dy ? T(1) : T(-1);
              for (int dx = 0; dx < 2; ++dx) {
                const int64_t xi = f.x0 + dx;
                if (xi < 0 || xi >= lw) continue;
                const T wx = dx ? f.fx : T(1) - f.fx;
                const T dwx = dx ? T(1) : T(-1);
                const int64_t k = vofs + (yi * lw + xi) * pixel_stride;
                const T* vp = value + k;
                T* gvp = grad_value + k;
                const T scale = weight * wx * wy;
                T dot = 0;
                for (int64_t c = 0; c < d.cd; ++c) {
                  dot += go[c] * vp[c];
                  gvp[c] += scale * go[c];
                }
                sampled_dot += wx * wy * dot;
                gx += dwx * wy * dot;
                gy += wx * dwy * dot;
              }
            }
            grad_attn[i] = sampled_dot;
            // Chain rule through x = u·w − 0.5 (and y = v·h − 0.5), zero where clamped.
            grad_loc[2 * i] = u_ok ? weight * gx * static_cast<T>(lw) : T(0);
            grad_loc[2 * i + 1] = v_ok ? weight * gy * static_cast<T>(lh) : T(0);
          }
        }
      }
    }
  });
}

Dims DimsOf(const at::Tensor& value, const at::Tensor& loc) {
  return {value.size(0), value.size(1), value.size(2), value.size(3), loc.size(1), loc.size(3), loc.size(4)};
}

SpatialShapes ShapesFromCtx(torch::autograd::AutogradContext* ctx) {
  const auto flat = ctx->saved_data["shapes"].toIntVector();
  SpatialShapes shapes;
  for (size_t i = 0; i + 1 < flat.size(); i += 2) shapes.emplace_back(flat[i], flat[i + 1]);
  return shapes;
}

class MsDeformAttnFunction : public torch::autograd::Function<MsDeformAttnFunction> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& value, const at::Tensor& loc,
                            const at::Tensor& attn, std::vector<int64_t> flat_shapes) {
    const at::Tensor v = value.contiguous(), s = loc.contiguous(), a = attn.contiguous();
    ctx->saved_data["shapes"] = flat_shapes;
    ctx->save_for_backward({v, s, a});
    SpatialShapes shapes;
    for (size_t i = 0; i + 1 < flat_shapes.size(); i += 2) {
      shapes.emplace_back(flat_shapes[i], flat_shapes[i + 1]);
    }
    const Dims d = DimsOf(v, s);
    const Levels lv = MakeLevels(shapes);
    at::Tensor out = at::zeros({d.bv, d.nq, d.hh * d.cd}, v.options());
    if (v.scalar_type() == at::kFloat) {
      ForwardFloat(d, lv, v.data_ptr<float>(), s.data_ptr<float>(), a.data_ptr<float>(), out.data_ptr<float>());
    } else {
      AT_DISPATCH_FLOATING_TYPES(v.scalar_type(), "ms_deform_attn_fused_fwd", [&] {
        Forward<scalar_t>(d, lv, v.data_ptr<scalar_t>(), s.data_ptr<scalar_t>(), a.data_ptr<scalar_t>(),
                          out.data_ptr<scalar_t>());
      });
    }
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const at::Tensor &v = saved[0], &s = saved[1], &a = saved[2];
    const at::Tensor go = grads[0].contiguous();
    const Dims d = DimsOf(v, s);
    const Levels lv = MakeLevels(ShapesFromCtx(ctx));
    at::Tensor gv = at::zeros_like(v);  // scatter target: must start at zero
    at::Tensor gs = at::empty_like(s);  // every element written by the kernel
    at::Tensor ga = at::empty_like(a);
    AT_DISPATCH_FLOATING_TYPES(v.scalar_type(), "ms_deform_attn_fused_bwd", [&] {
      Backward<scalar_t>(d, lv, v.data_ptr<scalar_t>(), s.data_ptr<scalar_t>(), a.data_ptr<scalar_t>(),
                         go.data_ptr<scalar_t>(), gv.data_ptr<scalar_t>(), gs.data_ptr<scalar_t>(),
                         ga.data_ptr<scalar_t>());
    });
    return {gv, gs, ga, at::Tensor()};
  }
};

}  // namespace

at::Tensor MsDeformAttnFused(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                             const at::Tensor& sampling_locations, const at::Tensor& attention_weights) {
  // The kernel reads host memory: on CUDA tensors the CUDA kernel stands in.
  if (value.is_cuda()) return MsDeformAttnCuda(value, spatial_shapes, sampling_locations, attention_weights);
  CheckMsDeformAttnArgs(value, spatial_shapes, {}, sampling_locations, attention_weights);
  std::vector<int64_t> flat;
  for (const auto& [h, w] : spatial_shapes) {
    flat.push_back(h);
    flat.push_back(w);
  }
  return MsDeformAttnFunction::apply(value, sampling_locations, attention_weights, flat);
}

}  // namespace tbp::model
