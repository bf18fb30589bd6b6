// TemporalModel: the swappable temporal model (docs/model.md, docs/temporal_models.md); plugins implement it.
//
//   Contract  Forward(bev_seq [B, T+1, C_bev, X, Y] oldest -> present, all in the present
//             ego frame; map_feat [B, C_map, X, Y] or an undefined tensor) ->
//             states [B, T'+1, C_state, X, Y], index 0 = the present.
//   Lifecycle CreateImplementationAs<TemporalModel>(kTemporalModelInterface, name, impl_options)
//             calls Configure(options); then Build(shape) creates the module (under the
//             seeded generator, model/model_part.h), once. module() is what the
//             checkpoint saves and loads under the "temporal." prefix.
//   Each implementation owns its input reduction (C_bev -> C_state).
//   Concurrency: Forward in eval mode must be safe from several threads.
#pragma once

#include <torch/torch.h>

#include <memory>

#include "core/registry.h"
#include "core/status.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

inline constexpr const char* kTemporalModelInterface = "TemporalModel";

struct TemporalShape {
  int64_t bev_channels = 0;    // C_bev
  int64_t map_channels = 0;    // C_map (0: no map prior)
  int64_t state_channels = 0;  // C_state
  int64_t past_frames = 3;     // T+1
  int64_t future_frames = 4;   // T'
  int64_t rows = 0;            // X
  int64_t cols = 0;            // Y
};

class TemporalModel : public Implementation {
 public:
  virtual Status Build(const TemporalShape& shape) = 0;
  virtual std::shared_ptr<torch::nn::Module> module() = 0;
  virtual torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& map_feat) = 0;
};

}  // namespace tbp::model
