// BevSelfAttention: BEVFormer's temporal self-attention with no previous BEV (docs/model.md
// BEVFormer): deformable attention of the BEV queries over themselves.
//
//   forward(query [B, Q, C], pos [B, Q, C], rows X, cols Y) -> [B, Q, C]:
//     the queue is [q, q] (bev_queue 2). From concat(q, q + pos) [B, Q, 2C]:
//     offsets = sampling_offsets(.) [2, Hh, 1, P, 2] (cells, divided by (Y, X)) and weights =
//     attention_weights(.) [2, Hh, P], softmax over the P points of each queue entry. Reference =
//     the query's own cell centre ((j + 0.5) / Y, (i + 0.5) / X) on the value "image" of X rows
//     and Y columns. Out = q + Dropout(output_proj(mean over the two entries of the sampled
//     values)). Both entries read the same value, so the mean is one MsDeformAttn call over 2P
//     points with each entry's weights halved.
//   Names/init as BEVFormer's TemporalSelfAttention (sampling_offsets, attention_weights,
//   value_proj, output_proj).
#pragma once

#include <torch/torch.h>

#include "model/names/model_namespace.h"
#include "model/posesync/spatial_cross_attention.h"

namespace tbp::model {

class BevSelfAttentionImpl : public torch::nn::Module {
 public:
  explicit BevSelfAttentionImpl(const DeformableAttentionConfig& config);  // levels must be 1
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& pos, int64_t rows, int64_t cols);

  torch::nn::Linear sampling_offsets{nullptr}, attention_weights{nullptr}, value_proj{nullptr}, output_proj{nullptr};
  torch::nn::Dropout dropout{nullptr};

 private:
  DeformableAttentionConfig config_;
};
TORCH_MODULE(BevSelfAttention);

// BEV cell centres as normalised (u, v) = ((j + 0.5) / cols, (i + 0.5) / rows), [rows * cols, 2].
torch::Tensor BevReferencePoints(int64_t rows, int64_t cols, torch::TensorOptions options);

}  // namespace tbp::model
