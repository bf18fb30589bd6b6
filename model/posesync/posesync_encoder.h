// PoseSyncEncoder: learned BEV queries on the present ego grid attend to one frame's camera
// features (docs/model.md). Frames are independent batch entries that share
// queries and weights: a window of T+1 frames is a batch of T+1 (or T+1 parts in the graph).
//
//   forward(feats: L levels [B, N, C, h_l, w_l], ref_cam [B, N, X*Y, D, 2], mask [B, N, X*Y, D])
//     -> bev [B, C, X, Y] (query q = i * Y + j: row i forward x, column j left y).
//   Value tokens = feats + cams_embeds[c] + level_embeds[l], levels flattened row-major.
//   Layer (post-norm, BEVFormer's order): [BevSelfAttention(q, pos) -> norm] ->
//     SpatialCrossAttention -> norm -> FFN (Linear C->F, ReLU, Dropout, Linear F->C, Dropout,
//     + identity) -> norm. Queries: bev_queries (Embedding X*Y x C); pos = concat(row_embed[i],
//     col_embed[j]) (learned, C/2 each), used by the self-attention only (no pos in SCA).
//   Names    bev_queries.weight, row_embed.weight, col_embed.weight, cams_embeds, level_embeds,
//            layers.<k>.{self_attn, norm_sa, cross_attn, norm_ca, ffn.{0,3}, norm_ffn}.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "model/names/model_namespace.h"
#include "model/posesync/bev_self_attention.h"
#include "model/posesync/posesync_inference.h"
#include "model/posesync/spatial_cross_attention.h"

namespace tbp::model {

struct PoseSyncEncoderConfig {
  int64_t rows = 200, cols = 200;  // X, Y
  int64_t cameras = 6;
  int64_t anchors = 4;  // D
  int64_t layers = 6;
  int64_t ffn_dims = 512;
  bool self_attention = true;
  int64_t self_attention_points = 4;
  DeformableAttentionConfig cross;  // embed_dims, heads, levels, points, dropout, kernel
  // Eval mode without autograd runs PoseSyncInference (posesync_inference.h) over chunks of at
  // most this many queries (fewer when the grid is small, so every thread gets several); false
  // keeps the module's own forward (the reference).
  bool fused_inference = true;
  int64_t inference_chunk = 1024;
};

class PoseSyncLayerImpl : public torch::nn::Module {
 public:
  explicit PoseSyncLayerImpl(const PoseSyncEncoderConfig& config);
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& pos, const torch::Tensor& value,
                        const SpatialShapes& shapes, const torch::Tensor& ref_cam, const torch::Tensor& mask);

  BevSelfAttention self_attn{nullptr};
  torch::nn::LayerNorm norm_sa{nullptr}, norm_ca{nullptr}, norm_ffn{nullptr};
  SpatialCrossAttention cross_attn{nullptr};
  torch::nn::Sequential ffn{nullptr};

 private:
  PoseSyncEncoderConfig config_;
};
TORCH_MODULE(PoseSyncLayer);

class PoseSyncEncoderImpl : public torch::nn::Module {
 public:
  explicit PoseSyncEncoderImpl(const PoseSyncEncoderConfig& config);
  // In eval mode with autograd off, on float32 CPU tensors (inputs and weights), with
  // fused_inference and the fused sampling kernel configured, this is
  // PoseSyncInference::Forward; tensors on a GPU take the module's own forward.
  torch::Tensor forward(const std::vector<torch::Tensor>& feats, const torch::Tensor& ref_cam,
                        const torch::Tensor& mask);
  // The attention's value tokens [B, N, Nv, C] (levels flattened row-major, plus the camera and
  // level embeddings) and the level shapes.
  std::pair<torch::Tensor, SpatialShapes> ValueTokens(const std::vector<torch::Tensor>& feats) const;
  const PoseSyncEncoderConfig& config() const { return config_; }
  void set_fused_inference(bool on) { config_.fused_inference = on; }

  torch::nn::Embedding bev_queries{nullptr}, row_embed{nullptr}, col_embed{nullptr};
  torch::Tensor cams_embeds, level_embeds;
  torch::nn::ModuleList layers{nullptr};

 private:
  PoseSyncEncoderConfig config_;
  std::unique_ptr<PoseSyncInference> inference_;
};
TORCH_MODULE(PoseSyncEncoder);

}  // namespace tbp::model
