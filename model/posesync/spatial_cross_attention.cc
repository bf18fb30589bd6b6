#include "model/posesync/spatial_cross_attention.h"

#include <cmath>
#include <vector>

namespace tbp::model {

namespace nn = torch::nn;

torch::Tensor HeadDirectionGrid(int64_t heads, int64_t groups, int64_t points) {
  // host: an init value, copied into a parameter while the module is still on the CPU
  torch::Tensor theta = torch::arange(heads, torch::kFloat) * (2.0 * M_PI / heads);
  torch::Tensor grid = torch::stack({theta.cos(), theta.sin()}, -1);  // [Hh, 2]
  grid = grid / std::get<0>(grid.abs().max(-1, true));
  grid = grid.view({heads, 1, 1, 2}).repeat({1, groups, points, 1}).clone();
  for (int64_t p = 0; p < points; ++p) grid.select(2, p).mul_(static_cast<double>(p + 1));
  return grid;
}

SpatialCrossAttentionImpl::SpatialCrossAttentionImpl(const DeformableAttentionConfig& c, int64_t anchors)
    : config_(c), anchors_(anchors) {
  TORCH_CHECK(c.embed_dims % c.heads == 0, "SpatialCrossAttention: embed_dims ", c.embed_dims,
              " must be divisible by heads ", c.heads);
  TORCH_CHECK(anchors >= 1 && c.points % anchors == 0, "SpatialCrossAttention: points ", c.points,
              " must be a multiple of the pillar anchors ", anchors);
  const int64_t hlp = c.heads * c.levels * c.points;
  sampling_offsets = register_module("sampling_offsets", nn::Linear(c.embed_dims, hlp * 2));
  attention_weights = register_module("attention_weights", nn::Linear(c.embed_dims, hlp));
  value_proj = register_module("value_proj", nn::Linear(c.embed_dims, c.embed_dims));
  output_proj = register_module("output_proj", nn::Linear(c.embed_dims, c.embed_dims));
  dropout = register_module("dropout", nn::Dropout(c.dropout));
  torch::NoGradGuard no_grad;
  sampling_offsets->weight.zero_();
  sampling_offsets->bias.copy_(HeadDirectionGrid(c.heads, c.levels, c.points).flatten() * c.offset_init_pixels);
  attention_weights->weight.zero_();
  attention_weights->bias.zero_();
  for (auto& lin : {value_proj, output_proj}) {
    nn::init::xavier_uniform_(lin->weight);
    lin->bias.zero_();
  }
}

torch::Tensor SpatialCrossAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& value,
                                                 const SpatialShapes& shapes, const torch::Tensor& ref_cam,
                                                 const torch::Tensor& mask) {
  const int64_t b = query.size(0), q = query.size(1), c = config_.embed_dims;
  const int64_t hh = config_.heads, l = config_.levels, p = config_.points, d = anchors_;
  TORCH_CHECK(query.dim() == 3 && query.size(2) == c, "SpatialCrossAttention: query must be [B, Q, ", c, "], got ",
              query.sizes());
  TORCH_CHECK(value.dim() == 4 && value.size(0) == b && value.size(3) == c,
              "SpatialCrossAttention: value must be [B, N, Nv, C], got ", value.sizes());
  const int64_t n = value.size(1);
  TORCH_CHECK(static_cast<int64_t>(shapes.size()) == l, "SpatialCrossAttention: ", shapes.size(),
              " feature levels given, the layer has ", l);
  TORCH_CHECK(ref_cam.sizes() == torch::IntArrayRef({b, n, q, d, 2}), "SpatialCrossAttention: ref_cam must be [", b,
              ", ", n, ", ", q, ", ", d, ", 2], got ", ref_cam.sizes());
  TORCH_CHECK(mask.sizes() == torch::IntArrayRef({b, n, q, d}),
              "SpatialCrossAttention: mask must be [B, N, Q, D], got ", mask.sizes());

  // Per query, shared by every camera. Filled element by element on the host (on a GPU each
  // write would be a kernel launch), then moved in one copy.
  torch::Tensor level_wh = torch::empty({l, 2}, query.options().device(torch::kCPU));
  for (int64_t i = 0; i < l; ++i) {
    level_wh[i][0] = static_cast<double>(shapes[i].second);
    level_wh[i][1] = static_cast<double>(shapes[i].first);
  }
  level_wh = level_wh.to(query.device());
  const torch::Tensor offsets =
      sampling_offsets(query).view({b, q, hh, l, p / d, d, 2}) / level_wh.view({1, 1, 1, l, 1, 1, 2});
  const torch::Tensor weights =
      torch::softmax(attention_weights(query).view({b, q, hh, l * p}), -1).view({b, q, hh, l, p});
  const torch::Tensor hit_mask = mask.any(-1);  // [B, N, Q] bool
  const torch::Tensor hit = hit_mask.to(query.scalar_type());
  const torch::Tensor values = value_proj(value).view({b, n, value.size(2), hh, c / hh});

  // Only the queries a camera sees are sampled for it (BEVFormer's rebatching): a camera sees
  // a fraction of the grid, and a missed query's slot would be multiplied by 0 anyway, so the
  // result and its gradients are those of sampling every query.
  std::vector<torch::Tensor> slots_per_sample;
  for (int64_t bi = 0; bi < b; ++bi) {
    torch::Tensor slots = torch::zeros({q, c}, query.options());
    for (int64_t cam = 0; cam < n; ++cam) {
      const torch::Tensor seen = hit_mask[bi][cam].nonzero().squeeze(1);  // int64 [S]
      const int64_t num_seen = seen.size(0);
      if (num_seen == 0) continue;
      // ref [S, D, 2] -> [S, 1, 1, 1, D, 2]; point p = g * D + k takes anchor k.
      const torch::Tensor ref = ref_cam[bi][cam].index_select(0, seen).view({num_seen, 1, 1, 1, d, 2});
      const torch::Tensor locations = (ref + offsets[bi].index_select(0, seen)).view({1, num_seen, hh, l, p, 2});
      const torch::Tensor sampled = MsDeformAttn(values[bi][cam].unsqueeze(0), shapes, {}, locations,
                                                 weights[bi].index_select(0, seen).unsqueeze(0), config_.kernel);
      slots = slots.index_add(0, seen, sampled[0]);
    }
    slots_per_sample.push_back(slots);
  }
  const torch::Tensor slots = torch::stack(slots_per_sample);           // [B, Q, C]
  const torch::Tensor count = hit.sum(1).clamp_min(1.0).unsqueeze(-1);  // [B, Q, 1]
  return query + dropout(output_proj(slots / count));
}

}  // namespace tbp::model
