#include "model/posesync/bev_self_attention.h"

namespace tbp::model {

namespace nn = torch::nn;

namespace {
constexpr int64_t kQueue = 2;  // BEVFormer's bev_queue: [prev_bev, q], here [q, q]
}

torch::Tensor BevReferencePoints(int64_t rows, int64_t cols, torch::TensorOptions options) {
  const torch::Tensor v = (torch::arange(rows, options) + 0.5) / rows;
  const torch::Tensor u = (torch::arange(cols, options) + 0.5) / cols;
  return torch::stack({u.view({1, cols}).expand({rows, cols}), v.view({rows, 1}).expand({rows, cols})}, -1)
      .reshape({rows * cols, 2});
}

BevSelfAttentionImpl::BevSelfAttentionImpl(const DeformableAttentionConfig& c) : config_(c) {
  TORCH_CHECK(c.levels == 1, "BevSelfAttention works on one BEV level, got ", c.levels);
  TORCH_CHECK(c.embed_dims % c.heads == 0, "BevSelfAttention: embed_dims must be divisible by heads");
  const int64_t hp = kQueue * c.heads * c.points;
  sampling_offsets = register_module("sampling_offsets", nn::Linear(kQueue * c.embed_dims, hp * 2));
  attention_weights = register_module("attention_weights", nn::Linear(kQueue * c.embed_dims, hp));
  value_proj = register_module("value_proj", nn::Linear(c.embed_dims, c.embed_dims));
  output_proj = register_module("output_proj", nn::Linear(c.embed_dims, c.embed_dims));
  dropout = register_module("dropout", nn::Dropout(c.dropout));
  torch::NoGradGuard no_grad;
  sampling_offsets->weight.zero_();
  // Head-major [Hh, queue, P, 2], the layout forward() views the output in.
  sampling_offsets->bias.copy_(HeadDirectionGrid(c.heads, kQueue, c.points).flatten());
  attention_weights->weight.zero_();
  attention_weights->bias.zero_();
  for (auto& lin : {value_proj, output_proj}) {
    nn::init::xavier_uniform_(lin->weight);
    lin->bias.zero_();
  }
}

torch::Tensor BevSelfAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& pos, int64_t rows,
                                            int64_t cols) {
  const int64_t b = query.size(0), q = query.size(1), c = config_.embed_dims;
  const int64_t hh = config_.heads, p = config_.points;
  TORCH_CHECK(q == rows * cols && query.size(2) == c && pos.sizes() == query.sizes(),
              "BevSelfAttention: query and pos must be [B, ", rows * cols, ", ", c, "], got ", query.sizes(), " and ",
              pos.sizes());
  const torch::Tensor joint = torch::cat({query, query + pos}, -1);
  // Head-major, as BEVFormer views its Linear output: [Hh, queue * levels(1), P, 2].
  const torch::Tensor offsets = sampling_offsets(joint).view({b, q, hh, kQueue, p, 2}) /
                                torch::tensor({static_cast<double>(cols), static_cast<double>(rows)}, query.options());
  const torch::Tensor weights =
      torch::softmax(attention_weights(joint).view({b, q, hh, kQueue, p}), -1) * (1.0 / kQueue);
  const torch::Tensor ref = BevReferencePoints(rows, cols, query.options()).view({1, q, 1, 1, 1, 2});
  const torch::Tensor locations = (ref + offsets).view({b, q, hh, 1, kQueue * p, 2});
  const torch::Tensor values = value_proj(query).view({b, q, hh, c / hh});
  const torch::Tensor sampled =
      MsDeformAttn(values, {{rows, cols}}, {}, locations, weights.view({b, q, hh, 1, kQueue * p}), config_.kernel);
  return query + dropout(output_proj(sampled));
}

}  // namespace tbp::model
