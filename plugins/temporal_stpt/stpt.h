// StptModel: TBP-Former's spatial-temporal pyramid transformer (docs/model.md).
//
//   Contract  forward(bev_seq [B, T+1, C_bev, X, Y] oldest -> present; map_feat [B, C_map, X, Y],
//             required when the map prior is on, ignored otherwise) -> states
//             [B, T'+1, C_state, X, Y]. One-shot: all T'+1 states are decoded in parallel.
//   Encoder   Time folded into channels: [B, (T+1)*C_bev, X, Y] -> stem conv3x3 + BN + ReLU to
//             dims[0]; level 0 = Swin blocks at X x Y; level l > 0 = conv3x3 stride 2 (pad 1,
//             so sizes are ceil(prev/2): 50, 25, 13, 7) + Swin blocks. Windows pad inside the
//             blocks (swin.h), so no size needs to be a multiple of the window or of 2^L.
//   Queries   separate_queries (SLQ on): learnable Q [T'+1, D, h, w] at the coarsest level
//             (D = dims.back()). SLQ off: one learnable query [1, D, h, w] plus a fixed
//             sinusoidal encoding of the time index t = 0..T' over the D channels (the standard
//             transformer form; nothing learnable separates the times). Init zero with
//             decoder_skip (the untrained decoder is then a U-Net over the encoder), normal(0, 1)
//             without it, so the time identity and the map prior start on the same scale.
//   Map prior map_prior (SPE on) and C_map > 0: prior = conv1x1(C_map -> D)(adaptive_avg_pool2d
//             (map_feat, (h, w))), ADDED to every time's query (coarsest level only; adaptive
//             pooling gives the coarsest size exactly for any X, Y). With C_map = 0 the prior is
//             off whatever the option says. SPE off: no prior parameters, map_feat ignored.
//   Decoder   Time folded into the batch: Z [B*(T'+1), h, w, D], row b*(T'+1) + t. Per level,
//             coarsest to finest: Swin decoder blocks (self-attention, cross-attention to that
//             level's encoder feature, MLP; the encoder feature is shared by the T'+1 rows of a
//             sample without copying), then for l > 0 ConvTranspose2d(k 2, s 2, dims[l] ->
//             dims[l-1]) cropped to level l-1's exact size (14 -> 13, 26 -> 25). decoder_skip
//             (default on): before level l's blocks, z += that level's encoder feature (the
//             same for the T'+1 rows of a sample); off: the encoder is read only through the
//             cross-attention, as in the paper. decoder_time_embedding (default off): then,
//             z[b, t] += decoder_time.<l>[t] (a learnable [T'+1, dims[l]], init zero,
//             broadcast over the cells), so every level knows its time. decoder_skip_motion
//             (default off): the skip of level l is skip_motion.<l>(encoder feature), a 3x3
//             conv dims[l] -> (T'+1)*dims[l] whose slice t is time t's skip (identity at init).
//             Then LayerNorm and
//             conv1x1 dims[0] -> C_state.
//   State 0   A decoded query like the others (query t = 0); it is "the present" because the
//             losses supervise it with the present labels, not by construction.
//   Depth     Stochastic depth rises linearly 0 -> drop_path over the encoder blocks in order and
//             falls drop_path -> 0 over the decoder blocks in order (coarsest decoder blocks drop
//             most, mirroring the encoder).
//   Names     stem.{conv,bn}, encoder.<l>.blocks.<k>.*, downsample.<l-1>, queries,
//             [time_encoding (buffer)], [map_prior], decoder.<l>.blocks.<k>.*, upsample.<l-1>
//             (level l -> l-1), norm_out, head, [decoder_time.<l>], [skip_motion.<l>]
//             (the optional ones registered last, in this order).
//   Concurrency: forward() in eval mode reads parameters and buffers only.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

#include "core/status.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"
#include "plugins/temporal_stpt/swin.h"

namespace tbp::plugins::stpt {

struct StptConfig {
  model::TemporalShape shape;
  std::vector<int64_t> dims;  // per level, finest first
  std::vector<int64_t> heads;
  std::vector<int64_t> encoder_depths;
  std::vector<int64_t> decoder_depths;
  int64_t window = 4;
  double mlp_ratio = 4.0;
  double drop_path = 0.1;
  bool separate_queries = true;         // SLQ
  bool map_prior = true;                // SPE
  bool decoder_skip = true;             // encoder feature added before each decoder level
  bool decoder_time_embedding = false;  // learnable per-time, per-level vector added there too
  bool decoder_skip_motion = false;     // the skip through a per-time 3x3 conv (identity at init)
  bool fused_inference = true;          // Swin blocks' eval-mode inference path (swin_inference.h)
};

// Fills the defaults documented in stpt_options.proto from the shape and checks everything
// (lengths agree, dims divisible by heads, positive sizes).
StatusOr<StptConfig> StptConfigFromOptions(const StptOptions& options, const model::TemporalShape& shape);

// Spatial size of each level for an input of size n: n, ceil(n/2), ceil(n/4), ...
std::vector<int64_t> StptLevelSizes(int64_t n, int64_t levels);

// Sinusoidal encoding [times, channels]: pe[t, 2k] = sin(t / 10000^(2k/C)), pe[t, 2k+1] = cos(...).
torch::Tensor SinusoidalTimeEncoding(int64_t times, int64_t channels);

class StptModelImpl : public torch::nn::Module {
 public:
  explicit StptModelImpl(const StptConfig& config);  // config as returned by StptConfigFromOptions
  torch::Tensor forward(const torch::Tensor& bev_seq, const torch::Tensor& map_feat = {});
  const StptConfig& config() const { return config_; }
  bool has_map_prior() const { return !map_prior.is_empty(); }

  torch::nn::Sequential stem{nullptr};
  torch::nn::ModuleList downsample{nullptr}, encoder{nullptr}, decoder{nullptr}, upsample{nullptr};
  torch::Tensor queries;        // [T'+1 or 1, D, h, w]
  torch::Tensor time_encoding;  // SLQ off: buffer [T'+1, D]
  torch::nn::Conv2d map_prior{nullptr};
  torch::nn::ParameterList decoder_time{nullptr};  // decoder_time_embedding: per level [T'+1, dims[l]]
  torch::nn::ModuleList skip_motion{nullptr};      // decoder_skip_motion: per level conv D -> (T'+1)*D
  torch::nn::LayerNorm norm_out{nullptr};
  torch::nn::Conv2d head{nullptr};

 private:
  StptConfig config_;
  std::vector<int64_t> rows_, cols_;  // per level
};
TORCH_MODULE(StptModel);

}  // namespace tbp::plugins::stpt
