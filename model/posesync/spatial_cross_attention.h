// SpatialCrossAttention: PoseSync's cross-view deformable attention (docs/model.md).
//
//   forward(query [B, Q, C], value [B, N, Nv, C] (image tokens of N cameras, levels flattened),
//           shapes (h_l, w_l) per level, ref_cam [B, N, Q, D, 2] normalised (u, v), hit mask
//           [B, N, Q, D] bool) -> [B, Q, C]:
//     offsets Δ = sampling_offsets(q) [Hh, L, P, 2] (pixels of level l, divided by (w_l, h_l))
//     and weights a = softmax over L·P of attention_weights(q) are computed ONCE per query,
//     not per camera (they do not depend on the camera). Point p = g·D + k uses anchor k.
//     For each camera c: S = ref_cam[c, q, k(p)] + Δ; slot_c = MsDeformAttn(value_proj(V_c), S, a).
//     hit[c, q] = any_k mask[c, q, k]; out = q + Dropout(output_proj(Σ_{c hit} slot_c /
//     max(1, Σ_c hit))): the sum over heights is the joint softmax over all L·P samples, the
//     mean runs over the cameras that see the pillar. Invalid anchors of a hit query are still
//     sampled (out-of-image samples read zeros), as BEVFormer does. No positional encoding.
//   Cameras are handled one at a time, and each samples only the queries it sees (gathered,
//   sampled by one MsDeformAttn call that at::parallel_for spreads over cores, scattered back):
//   a camera sees about a third of the grid, so this does a third of the sampling work, and
//   peak memory is one camera's sampling locations.
//   Names    sampling_offsets, attention_weights, value_proj, output_proj (BEVFormer's).
//   Init     BEVFormer's: offsets weight 0, bias = head direction (cos, sin) scaled to max-abs
//            1, times (p + 1) and offset_init_pixels; attention weights 0 (uniform);
//            projections xavier-uniform, bias 0.
#pragma once

#include <torch/torch.h>

#include "model/attention/deformable_attention.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

struct DeformableAttentionConfig {
  int64_t embed_dims = 256;
  int64_t heads = 8;
  int64_t levels = 4;
  int64_t points = 8;
  double dropout = 0.1;
  // Initial sampling offsets in feature pixels: offset_init_pixels * (p + 1) along head h's
  // direction (BEVFormer's 1; PoseSyncOptions.cross_offset_init_pixels).
  double offset_init_pixels = 1.0;
  MsDeformAttnOptions kernel;
};

// BEVFormer's sampling-offset bias: [heads, groups, points, 2], head h pointing at angle
// 2πh/heads, scaled so its max-abs component is 1, times (p + 1) for point p.
torch::Tensor HeadDirectionGrid(int64_t heads, int64_t groups, int64_t points);

class SpatialCrossAttentionImpl : public torch::nn::Module {
 public:
  SpatialCrossAttentionImpl(const DeformableAttentionConfig& config, int64_t anchors);
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& value, const SpatialShapes& shapes,
                        const torch::Tensor& ref_cam, const torch::Tensor& mask);

  torch::nn::Linear sampling_offsets{nullptr}, attention_weights{nullptr}, value_proj{nullptr}, output_proj{nullptr};
  torch::nn::Dropout dropout{nullptr};

 private:
  DeformableAttentionConfig config_;
  int64_t anchors_;
};
TORCH_MODULE(SpatialCrossAttention);

}  // namespace tbp::model
