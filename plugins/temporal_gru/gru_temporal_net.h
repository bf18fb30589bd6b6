// The whole GRU temporal model (docs/model.md, deterministic): FIERY's temporal block
// gives the present state s0, a spatial-GRU future prediction rolls it T' steps forward.
//
//   forward(bev_seq [B, T+1, C_bev, X, Y] oldest -> present) -> states [B, T'+1, C_state, X, Y]
//            states[:, 0] = s0 = Present(bev_seq); states[:, 1..T'] = the future predictions.
//   GRU input  FIERY feeds the GRU z broadcast over X, Y (at eval z = mu of the present
//            distribution, a function of s0 through GAP). There is no distribution here. A zero
//            input, the literal deterministic reading, would leave the first GRU's weights on
//            the input channels without gradient; so the input is a learned per-future-step
//            embedding `future_input` [T', latent, 1, 1] (initialised N(0, 1), the prior's
//            scale), broadcast over B, X, Y: the same shape and spatial constancy as FIERY's z,
//            and the GRU can tell the steps apart.
//   Names    temporal.* (fiery_temporal.h), future_input, future.* (spatial_gru.h)
//   Grid     no grid size is baked into the weights: any X, Y (odd sizes included) works.
//   Concurrency  forward() in eval mode keeps no state: safe from several threads.
#pragma once

#include <torch/torch.h>

#include <cstdint>

#include "core/status.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_gru/fiery_temporal.h"
#include "plugins/temporal_gru/gru_options.pb.h"
#include "plugins/temporal_gru/spatial_gru.h"

namespace tbp::plugins::gru {

struct GruNetOptions {
  int64_t bev_channels = 0;    // C_bev
  int64_t state_channels = 0;  // C_state (>= 2)
  int64_t future_frames = 4;   // T' (>= 1)
  int64_t latent_channels = 32;
  int64_t temporal_blocks = 2;  // resolved (no "0 = auto" here)
  int64_t gru_blocks = 3;
  int64_t res_layers = 3;
  bool pyramid_pooling = true;
};

// Checks `options` against `shape` and resolves temporal_blocks = 0 to past_frames - 1.
StatusOr<GruNetOptions> GruNetConfigFromOptions(const GruOptions& options, const model::TemporalShape& shape);

class GruTemporalNetImpl : public torch::nn::Module {
 public:
  explicit GruTemporalNetImpl(const GruNetOptions& options);
  torch::Tensor forward(const torch::Tensor& bev_seq);
  torch::Tensor Present(const torch::Tensor& bev_seq);  // s0 [B, C_state, X, Y]
  // The GRU input for a batch and grid: future_input broadcast to [B, T', latent, X, Y].
  torch::Tensor FutureInputs(int64_t batch, int64_t rows, int64_t cols) const;

  const GruNetOptions& options() const { return options_; }

  FieryTemporal temporal{nullptr};
  torch::Tensor future_input;  // [T', latent, 1, 1]
  FuturePrediction future{nullptr};

 private:
  GruNetOptions options_;
};
TORCH_MODULE(GruTemporalNet);

}  // namespace tbp::plugins::gru
