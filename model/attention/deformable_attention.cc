// Argument checks, dispatch, the grid_sample reference and the naive loop. The fused kernel
// lives in ms_deform_attn_fused.cc, the CUDA one in ms_deform_attn_cuda.{cc,cu}.
#include "model/attention/deformable_attention.h"

#include <cmath>
#include <sstream>

#include "model/attention/ms_deform_attn_cuda.h"

namespace tbp::model {
namespace {

std::string ShapeString(const SpatialShapes& shapes) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < shapes.size(); ++i) {
    os << (i ? ", " : "") << "(" << shapes[i].first << "," << shapes[i].second << ")";
  }
  os << "]";
  return os.str();
}

}  // namespace

void CheckMsDeformAttnArgs(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                           const std::vector<int64_t>& level_start_index, const at::Tensor& sampling_locations,
                           const at::Tensor& attention_weights) {
  TORCH_CHECK(value.defined() && sampling_locations.defined() && attention_weights.defined(),
              "MsDeformAttn: value, sampling_locations and attention_weights must be defined");
  TORCH_CHECK(value.dim() == 4, "MsDeformAttn: value must be [Bv, Nv, Hh, Cd], got ", value.sizes());
  TORCH_CHECK(sampling_locations.dim() == 6 && sampling_locations.size(5) == 2,
              "MsDeformAttn: sampling_locations must be [Bv, Nq, Hh, L, P, 2], got ", sampling_locations.sizes());
  TORCH_CHECK(attention_weights.dim() == 5, "MsDeformAttn: attention_weights must be [Bv, Nq, Hh, L, P], got ",
              attention_weights.sizes());
  const at::Device device = value.device();
  TORCH_CHECK(device.is_cpu() || device.is_cuda(), "MsDeformAttn: value must be a CPU or CUDA tensor, got one on ",
              device);
  TORCH_CHECK(sampling_locations.device() == device, "MsDeformAttn: sampling_locations is on ",
              sampling_locations.device(), " but value is on ", device, "; all tensors must be on one device");
  TORCH_CHECK(attention_weights.device() == device, "MsDeformAttn: attention_weights is on ",
              attention_weights.device(), " but value is on ", device, "; all tensors must be on one device");
  const auto dtype = value.scalar_type();
  TORCH_CHECK(dtype == at::kFloat || dtype == at::kDouble, "MsDeformAttn: value must be float32 or float64, got ",
              dtype);
  TORCH_CHECK(sampling_locations.scalar_type() == dtype && attention_weights.scalar_type() == dtype,
              "MsDeformAttn: dtype mismatch: value ", dtype, ", sampling_locations ", sampling_locations.scalar_type(),
              ", attention_weights ", attention_weights.scalar_type());

  const int64_t bv = value.size(0), nv = value.size(1), hh = value.size(2);
  const int64_t levels = static_cast<int64_t>(spatial_shapes.size());
  TORCH_CHECK(levels > 0, "MsDeformAttn: spatial_shapes is empty");
  TORCH_CHECK(sampling_locations.size(0) == bv && sampling_locations.size(2) == hh, "MsDeformAttn: sampling_locations ",
              sampling_locations.sizes(), " disagrees with value ", value.sizes(), " in Bv (dim 0) or Hh (dim 2)");
  TORCH_CHECK(sampling_locations.size(3) == levels, "MsDeformAttn: sampling_locations has ", sampling_locations.size(3),
              " levels (dim 3) but spatial_shapes has ", levels, " ", ShapeString(spatial_shapes));
  TORCH_CHECK(attention_weights.sizes() == sampling_locations.sizes().slice(0, 5), "MsDeformAttn: attention_weights ",
              attention_weights.sizes(), " must equal sampling_locations ", sampling_locations.sizes(),
              " without its last dim");

  int64_t total = 0;
  for (int64_t l = 0; l < levels; ++l) {
    const auto [h, w] = spatial_shapes[l];
    TORCH_CHECK(h > 0 && w > 0, "MsDeformAttn: level ", l, " has non-positive shape ", ShapeString(spatial_shapes));
    if (!level_start_index.empty()) {
      TORCH_CHECK(static_cast<int64_t>(level_start_index.size()) == levels && level_start_index[l] == total,
                  "MsDeformAttn: level_start_index must be the exclusive cumsum of h*w over ",
                  ShapeString(spatial_shapes), "; entry ", l, " should be ", total);
    }
    total += h * w;
  }
  TORCH_CHECK(total == nv, "MsDeformAttn: value has Nv = ", nv, " tokens but spatial_shapes ",
              ShapeString(spatial_shapes), " sum to ", total);
}

#if !defined(TBP_WITH_CUDA)
// The default build has no CUDA kernel: kFused and kNaive on a CUDA tensor end here.
at::Tensor MsDeformAttnCuda(const at::Tensor& value, const SpatialShapes&, const at::Tensor&, const at::Tensor&) {
  TORCH_CHECK(false, "MsDeformAttn: the tensors are on ", value.device(),
              " but this build of tbp has no CUDA (configure with -DTBP_CUDA=ON)");
}
#endif

at::Tensor MsDeformAttn(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                        const std::vector<int64_t>& level_start_index, const at::Tensor& sampling_locations,
                        const at::Tensor& attention_weights, const MsDeformAttnOptions& options) {
  CheckMsDeformAttnArgs(value, spatial_shapes, level_start_index, sampling_locations, attention_weights);
  switch (options.impl) {
    case MsDeformAttnImpl::kReference:
      return MsDeformAttnReference(value, spatial_shapes, sampling_locations, attention_weights, options.query_chunk);
    case MsDeformAttnImpl::kFused:
      return MsDeformAttnFused(value, spatial_shapes, sampling_locations, attention_weights);
    case MsDeformAttnImpl::kNaive:
      return MsDeformAttnNaive(value, spatial_shapes, sampling_locations, attention_weights);
  }
  TORCH_CHECK(false, "MsDeformAttn: unknown implementation");
}

at::Tensor MsDeformAttn(const at::Tensor& value, const at::Tensor& spatial_shapes, const at::Tensor& level_start_index,
                        const at::Tensor& sampling_locations, const at::Tensor& attention_weights,
                        const MsDeformAttnOptions& options) {
  TORCH_CHECK(spatial_shapes.defined() && spatial_shapes.dim() == 2 && spatial_shapes.size(1) == 2 &&
                  spatial_shapes.scalar_type() == at::kLong,
              "MsDeformAttn: spatial_shapes must be an int64 tensor [L, 2]");
  const auto shapes_cpu = spatial_shapes.to(at::kCPU).contiguous();
  SpatialShapes shapes;
  const int64_t* s = shapes_cpu.data_ptr<int64_t>();
  for (int64_t l = 0; l < shapes_cpu.size(0); ++l) shapes.emplace_back(s[2 * l], s[2 * l + 1]);
  std::vector<int64_t> starts;
  if (level_start_index.defined()) {
    TORCH_CHECK(level_start_index.dim() == 1 && level_start_index.scalar_type() == at::kLong,
                "MsDeformAttn: level_start_index must be an int64 tensor [L]");
    const auto starts_cpu = level_start_index.to(at::kCPU).contiguous();
    starts.assign(starts_cpu.data_ptr<int64_t>(), starts_cpu.data_ptr<int64_t>() + starts_cpu.numel());
    // An explicit but empty tensor must not silently mean "compute it".
    TORCH_CHECK(!starts.empty() || shapes.empty(),
                "MsDeformAttn: level_start_index is empty but spatial_shapes is not");
  }
  return MsDeformAttn(value, shapes, starts, sampling_locations, attention_weights, options);
}

// grid_sample form of the reference. Levels are accumulated one at a time and queries processed in
// chunks, so the largest temporary is [Bv·Hh, Cd, chunk, P] rather than [.., Nq, L·P].
at::Tensor MsDeformAttnReference(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                                 const at::Tensor& sampling_locations, const at::Tensor& attention_weights,
                                 int64_t query_chunk) {
  CheckMsDeformAttnArgs(value, spatial_shapes, {}, sampling_locations, attention_weights);
  namespace F = torch::nn::functional;
  const int64_t bv = value.size(0), hh = value.size(2), cd = value.size(3);
  const int64_t nq = sampling_locations.size(1), p = sampling_locations.size(4);
  const int64_t levels = static_cast<int64_t>(spatial_shapes.size());

  // Per-level value maps [Bv·Hh, Cd, h, w]: channel index h·Cd+c splits with Hh outer, which
  // is what the final view back to [Bv, Hh·Cd, Nq] expects.
  std::vector<at::Tensor> maps;
  int64_t start = 0;
  for (const auto& [h, w] : spatial_shapes) {
    maps.push_back(value.narrow(1, start, h * w).flatten(2).transpose(1, 2).reshape({bv * hh, cd, h, w}));
    start += h * w;
  }
  // nan_to_num first: clamp would pass NaN through to grid_sample's integer arithmetic.
  const at::Tensor grid = sampling_locations.nan_to_num(kLocationClampMin, kLocationClampMax, kLocationClampMin)
                                  .clamp(kLocationClampMin, kLocationClampMax) *
                              2.0 -
                          1.0;
  const auto opts = F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(false);

  const int64_t chunk = query_chunk > 0 ? query_chunk : std::max<int64_t>(nq, 1);
  std::vector<at::Tensor> outs;
  for (int64_t q0 = 0; q0 < nq; q0 += chunk) {
    const int64_t n = std::min(chunk, nq - q0);
    const at::Tensor g = grid.narrow(1, q0, n);
    const at::Tensor a = attention_weights.narrow(1, q0, n);
    at::Tensor acc;
    for (int64_t l = 0; l < levels; ++l) {
      const at::Tensor g_l = g.select(3, l).permute({0, 2, 1, 3, 4}).reshape({bv * hh, n, p, 2});
      const at::Tensor a_l = a.select(3, l).permute({0, 2, 1, 3}).reshape({bv * hh, 1, n, p});
      const at::Tensor o_l = F::grid_sample(maps[l], g_l, opts);  // [Bv·Hh, Cd, n, P]
      const at::Tensor term = (o_l * a_l).sum(-1);                // [Bv·Hh, Cd, n]
      acc = acc.defined() ? acc + term : term;
    }
    outs.push_back(acc.view({bv, hh * cd, n}).transpose(1, 2));
  }
  if (outs.empty()) return at::zeros({bv, 0, hh * cd}, value.options());
  return (outs.size() == 1 ? outs[0] : at::cat(outs, 1)).contiguous();
}

namespace {

// Bilinear hat weight: pixel centre j gets max(0, 1 − |x − j|). Summing it over every pixel
// is bilinear interpolation with zero padding without any floor/corner logic, which keeps
// this path independent of the other two.
template <typename T>
T Hat(T d) {
  const T a = std::abs(d);
  return a < T(1) ? T(1) - a : T(0);
}

template <typename T>
void NaiveLoop(const at::Tensor& value, const SpatialShapes& shapes, const at::Tensor& loc, const at::Tensor& attn,
               at::Tensor& out) {
  const auto v = value.accessor<T, 4>();
  const auto s = loc.accessor<T, 6>();
  const auto a = attn.accessor<T, 5>();
  auto o = out.accessor<T, 3>();
  const int64_t bv = v.size(0), hh = v.size(2), cd = v.size(3);
  const int64_t nq = s.size(1), levels = s.size(3), np = s.size(4);
  for (int64_t b = 0; b < bv; ++b) {
    for (int64_t q = 0; q < nq; ++q) {
      for (int64_t h = 0; h < hh; ++h) {
        for (int64_t c = 0; c < cd; ++c) {
          T sum = 0;
          int64_t start = 0;
          for (int64_t l = 0; l < levels; ++l) {
            const int64_t lh = shapes[l].first, lw = shapes[l].second;
            for (int64_t p = 0; p < np; ++p) {
              T u = s[b][q][h][l][p][0], vv = s[b][q][h][l][p][1];
              if (!std::isfinite(u) || !std::isfinite(vv)) continue;
              u = std::min<T>(std::max<T>(u, kLocationClampMin), kLocationClampMax);
              vv = std::min<T>(std::max<T>(vv, kLocationClampMin), kLocationClampMax);
              const T x = u * lw - T(0.5), y = vv * lh - T(0.5);
              T sample = 0;
              for (int64_t yi = 0; yi < lh; ++yi) {
                const T wy = Hat<T>(y - yi);
                if (wy == 0) continue;
                for (int64_t xi = 0; xi < lw; ++xi) {
                  sample += wy * Hat<T>(x - xi) * v[b][start + yi * lw + xi][h][c];
                }
              }
              sum += a[b][q][h][l][p] * sample;
            }
            start += lh * lw;
          }
          o[b][q][h * cd + c] = sum;
        }
      }
    }
  }
}

}  // namespace

at::Tensor MsDeformAttnNaive(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                             const at::Tensor& sampling_locations, const at::Tensor& attention_weights) {
  // The loops read host memory: on CUDA tensors the CUDA kernel stands in (with autograd).
  if (value.is_cuda()) return MsDeformAttnCuda(value, spatial_shapes, sampling_locations, attention_weights);
  CheckMsDeformAttnArgs(value, spatial_shapes, {}, sampling_locations, attention_weights);
  at::NoGradGuard no_grad;  // documented: no autograd history
  const at::Tensor v = value.detach().contiguous();
  const at::Tensor s = sampling_locations.detach().contiguous();
  const at::Tensor a = attention_weights.detach().contiguous();
  at::Tensor out = at::zeros({v.size(0), s.size(1), v.size(2) * v.size(3)}, v.options());
  AT_DISPATCH_FLOATING_TYPES(v.scalar_type(), "ms_deform_attn_naive",
                             [&] { NaiveLoop<scalar_t>(v, spatial_shapes, s, a, out); });
  return out;
}

}  // namespace tbp::model
