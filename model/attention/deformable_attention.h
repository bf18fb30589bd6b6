// Multi-scale, multi-head, multi-point deformable attention (docs/model.md), CPU and CUDA.
//
// Contract
//   Inputs
//     value               [Bv, Nv, Hh, Cd]      float32 or float64, on the CPU or a CUDA device.
//                                               Nv = Σ_l h_l·w_l, levels flattened row-major
//                                               (pixel k = y·w_l + x).
//     spatial_shapes      L pairs (h_l, w_l), or an int64 tensor [L, 2].
//     level_start_index   exclusive cumsum of h_l·w_l (L entries, or an int64 tensor [L]); an
//                         empty vector means "compute it". Any other value is rejected.
//     sampling_locations  [Bv, Nq, Hh, L, P, 2] normalised (x = u along width, y = v along
//                         height); 0 and 1 are the outer image edges (align_corners = false).
//     attention_weights   [Bv, Nq, Hh, L, P] (already softmaxed by the caller).
//     Devices: value, sampling_locations and attention_weights on one device (CPU or CUDA);
//     the tensor form's level tables may be anywhere (they are read on the host).
//   Output
//     [Bv, Nq, Hh·Cd]: out[b,q,h·Cd+c] = Σ_{l,p} A[b,q,h,l,p] · bilinear(V_l[b,:,h,c], S[b,q,h,l,p])
//     with zero padding outside the image, pixel coordinate = u·w_l − 0.5 (grid_sample,
//     align_corners = false).
//   Locations are clamped to [kLocationClampMin, kLocationClampMax] before sampling (points
//   behind a camera arrive as huge values); non-finite locations contribute zero. A clamped
//   coordinate gets zero gradient, as torch.clamp does.
//   Errors: shape, dtype, device or level-table mismatches throw c10::Error (TORCH_CHECK) with
//   a message naming the offending argument and shapes. Node code converts that to tbp::Status
//   at the node boundary (core/torch_guard.h); this layer is plain LibTorch.
//   Implementations (MsDeformAttnImpl):
//     kReference  grid_sample per level, accumulated per level, queries in chunks of
//                 `query_chunk` so the forward's memory stays bounded; autograd gives every
//                 gradient. (With grad enabled autograd keeps each chunk's samples for the
//                 backward, so the bound is on peak temporaries, not on saved tensors.)
//     kFused      hand-written forward and backward (custom torch::autograd::Function),
//                 at::parallel_for over (batch, query) forward and (batch, head) backward.
//     kNaive      scalar loops straight from the definition (every pixel weighted by the
//                 bilinear hat function). O(Nq·Nv) per head: small sizes and tests only;
//                 it returns a tensor with no autograd history.
//   CUDA tensors: kFused and kNaive step aside to the CUDA kernel (ms_deform_attn_cuda.h: the
//     same sampling, clamping and zero padding, forward and backward, with autograd);
//     kReference runs as it is, grid_sample on CUDA. A build without -DTBP_CUDA=ON has no CUDA
//     kernel: kFused and kNaive then throw, naming the device. On CUDA, grad wrt value is not
//     bit-deterministic (atomicAdd order; ms_deform_attn_cuda_launch.h); the forward is.
//   Concurrency: pure functions, no state; safe to call from many threads.
//   Example
//     auto out = tbp::model::MsDeformAttn(value, {{28, 60}, {14, 30}}, {}, loc, attn);
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <utility>
#include <vector>

#include "model/kernels/vector_kernels.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

// Clamp range for normalised locations: wide enough that a clamped point is always outside
// the image (zero contribution), small enough that pixel arithmetic never overflows.
inline constexpr double kLocationClampMin = kernels::kSampleClampMin;
inline constexpr double kLocationClampMax = kernels::kSampleClampMax;

enum class MsDeformAttnImpl { kReference, kFused, kNaive };

struct MsDeformAttnOptions {
  MsDeformAttnImpl impl = MsDeformAttnImpl::kFused;
  // kReference only: queries per grid_sample call; <= 0 means all queries at once.
  int64_t query_chunk = 4096;
};

using SpatialShapes = std::vector<std::pair<int64_t, int64_t>>;  // (h_l, w_l)

at::Tensor MsDeformAttn(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                        const std::vector<int64_t>& level_start_index, const at::Tensor& sampling_locations,
                        const at::Tensor& attention_weights, const MsDeformAttnOptions& options = {});

// Tensor form of the level table, as BEVFormer passes it: spatial_shapes int64 [L, 2],
// level_start_index int64 [L] (an undefined tensor means "compute it").
at::Tensor MsDeformAttn(const at::Tensor& value, const at::Tensor& spatial_shapes, const at::Tensor& level_start_index,
                        const at::Tensor& sampling_locations, const at::Tensor& attention_weights,
                        const MsDeformAttnOptions& options = {});

// The three implementations, callable directly (same arguments and checks as MsDeformAttn).
at::Tensor MsDeformAttnReference(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                                 const at::Tensor& sampling_locations, const at::Tensor& attention_weights,
                                 int64_t query_chunk);
at::Tensor MsDeformAttnFused(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                             const at::Tensor& sampling_locations, const at::Tensor& attention_weights);
at::Tensor MsDeformAttnNaive(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                             const at::Tensor& sampling_locations, const at::Tensor& attention_weights);

// Throws c10::Error unless the arguments agree (see the contract above). The per-impl entry
// points call it; exposed so callers can validate once up front.
void CheckMsDeformAttnArgs(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                           const std::vector<int64_t>& level_start_index, const at::Tensor& sampling_locations,
                           const at::Tensor& attention_weights);

}  // namespace tbp::model
