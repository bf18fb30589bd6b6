#include "model/posesync/posesync_encoder.h"

namespace tbp::model {

namespace nn = torch::nn;

PoseSyncLayerImpl::PoseSyncLayerImpl(const PoseSyncEncoderConfig& c) : config_(c) {
  const int64_t dims = c.cross.embed_dims;
  if (c.self_attention) {
    DeformableAttentionConfig sa = c.cross;
    sa.levels = 1;
    sa.points = c.self_attention_points;
    self_attn = register_module("self_attn", BevSelfAttention(sa));
    norm_sa = register_module("norm_sa", nn::LayerNorm(nn::LayerNormOptions({dims})));
  }
  cross_attn = register_module("cross_attn", SpatialCrossAttention(c.cross, c.anchors));
  norm_ca = register_module("norm_ca", nn::LayerNorm(nn::LayerNormOptions({dims})));
  ffn = register_module("ffn", nn::Sequential(nn::Linear(dims, c.ffn_dims), nn::ReLU(), nn::Dropout(c.cross.dropout),
                                              nn::Linear(c.ffn_dims, dims), nn::Dropout(c.cross.dropout)));
  norm_ffn = register_module("norm_ffn", nn::LayerNorm(nn::LayerNormOptions({dims})));
}

torch::Tensor PoseSyncLayerImpl::forward(const torch::Tensor& query, const torch::Tensor& pos,
                                         const torch::Tensor& value, const SpatialShapes& shapes,
                                         const torch::Tensor& ref_cam, const torch::Tensor& mask) {
  torch::Tensor q = query;
  if (self_attn) q = norm_sa(self_attn(q, pos, config_.rows, config_.cols));
  q = norm_ca(cross_attn(q, value, shapes, ref_cam, mask));
  return norm_ffn(q + ffn->forward(q));
}

PoseSyncEncoderImpl::PoseSyncEncoderImpl(const PoseSyncEncoderConfig& c) : config_(c) {
  const int64_t dims = c.cross.embed_dims;
  TORCH_CHECK(dims % 2 == 0, "PoseSyncEncoder: embed_dims must be even (row/column position halves)");
  bev_queries = register_module("bev_queries", nn::Embedding(c.rows * c.cols, dims));
  row_embed = register_module("row_embed", nn::Embedding(c.rows, dims / 2));
  col_embed = register_module("col_embed", nn::Embedding(c.cols, dims / 2));
  // host: parameters are drawn on the CPU (the seeded draws); module->to() moves them
  cams_embeds = register_parameter("cams_embeds", torch::randn({c.cameras, dims}));
  // host: drawn on the CPU like cams_embeds; module->to() moves it
  level_embeds = register_parameter("level_embeds", torch::randn({c.cross.levels, dims}));
  layers = register_module("layers", nn::ModuleList());
  for (int64_t k = 0; k < c.layers; ++k) layers->push_back(PoseSyncLayer(c));
  {
    // BEVFormer: queries and position tables uniform [0, 1), embeddings normal.
    torch::NoGradGuard no_grad;
    nn::init::uniform_(row_embed->weight);
    nn::init::uniform_(col_embed->weight);
  }
  inference_ = std::make_unique<PoseSyncInference>(*this, c.inference_chunk);
}

std::pair<torch::Tensor, SpatialShapes> PoseSyncEncoderImpl::ValueTokens(
    const std::vector<torch::Tensor>& feats) const {
  const int64_t levels = config_.cross.levels, dims = config_.cross.embed_dims, n = config_.cameras;
  TORCH_CHECK(static_cast<int64_t>(feats.size()) == levels, "PoseSyncEncoder: ", feats.size(),
              " feature levels given, the encoder is built for ", levels);
  const int64_t b = feats[0].size(0);
  SpatialShapes shapes;
  std::vector<torch::Tensor> tokens;
  for (int64_t l = 0; l < levels; ++l) {
    const torch::Tensor& f = feats[l];
    TORCH_CHECK(f.dim() == 5 && f.size(0) == b && f.size(1) == n && f.size(2) == dims, "PoseSyncEncoder: feats[", l,
                "] must be [", b, ", ", n, ", ", dims, ", h, w], got ", f.sizes());
    shapes.emplace_back(f.size(3), f.size(4));
    // [B, N, C, h, w] -> [B, N, h*w, C], plus which camera and which level it is.
    tokens.push_back(f.flatten(3).transpose(2, 3) + cams_embeds.view({1, n, 1, dims}) +
                     level_embeds[l].view({1, 1, 1, dims}));
  }
  return {torch::cat(tokens, 2), shapes};
}

namespace {

// The fused path reads host memory: the inputs and the weights must all be on the CPU.
bool AllOnCpu(const std::vector<torch::Tensor>& feats, const torch::Tensor& ref_cam, const torch::Tensor& mask,
              const torch::Tensor& weight) {
  for (const torch::Tensor& f : feats) {
    if (!f.is_cpu()) return false;
  }
  // An undefined mask keeps the fused path's error message.
  return ref_cam.is_cpu() && (!mask.defined() || mask.is_cpu()) && weight.is_cpu();
}

}  // namespace

torch::Tensor PoseSyncEncoderImpl::forward(const std::vector<torch::Tensor>& feats, const torch::Tensor& ref_cam,
                                           const torch::Tensor& mask) {
  const bool float_cpu = !feats.empty() && feats[0].scalar_type() == at::kFloat &&
                         bev_queries->weight.scalar_type() == at::kFloat &&
                         AllOnCpu(feats, ref_cam, mask, bev_queries->weight);
  if (config_.fused_inference && config_.cross.kernel.impl == MsDeformAttnImpl::kFused && !is_training() &&
      !at::GradMode::is_enabled() && float_cpu) {
    return inference_->Forward(feats, ref_cam, mask);
  }
  const int64_t dims = config_.cross.embed_dims, rows = config_.rows, cols = config_.cols;
  const auto [value, shapes] = ValueTokens(feats);
  const int64_t b = value.size(0);
  const torch::Tensor pos = torch::cat({row_embed->weight.view({rows, 1, dims / 2}).expand({rows, cols, dims / 2}),
                                        col_embed->weight.view({1, cols, dims / 2}).expand({rows, cols, dims / 2})},
                                       -1)
                                .reshape({1, rows * cols, dims})
                                .expand({b, rows * cols, dims});
  torch::Tensor q = bev_queries->weight.unsqueeze(0).expand({b, rows * cols, dims});
  for (const auto& layer : *layers) q = layer->as<PoseSyncLayer>()->forward(q, pos, value, shapes, ref_cam, mask);
  return q.transpose(1, 2).reshape({b, dims, rows, cols});
}

}  // namespace tbp::model
