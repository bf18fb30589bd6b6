// Conv3dNet: the whole MotionNet-style temporal model (docs/model.md): the STPN
// (stpn.h) followed by a one-shot head that decodes every output time at once.
//
//   Input    forward(bev_seq [B, T+1, C_bev, X, Y]), oldest -> present.
//   Output   states [B, T'+1, C_state, X, Y]; states[:, 0] is the present.
//   Head     conv1x1 (with bias) widths[0] -> (T'+1)*C_state on the STPN's present feature map,
//            viewed as [B, T'+1, C_state, X, Y]: output channel t*C_state + c is state t,
//            channel c. MotionNet decodes its 20 future displacements the same way, in one
//            shot; the present (t = 0) is simply the head's first slice, so the present and
//            the futures share one feature map and differ only by their head weights.
//   Names    stpn.* (stpn.h), head.{weight,bias}.
//   Concurrency: forward() keeps no state; in eval mode it is safe from several threads.
#pragma once

#include <torch/torch.h>

#include "core/status.h"
#include "model/temporal/temporal_model.h"
#include "plugins/temporal_conv3d/stpn.h"

namespace tbp {
class Conv3dOptions;
}

namespace tbp::plugins {

struct Conv3dNetOptions {
  StpnOptions stpn;
  int64_t state_channels = 0;  // C_state
  int64_t future_frames = 4;   // T'
};

// The module options for `options` on `shape` (defaults filled, values checked).
StatusOr<Conv3dNetOptions> Conv3dNetConfigFromOptions(const Conv3dOptions& options, const model::TemporalShape& shape);

class Conv3dNetImpl : public torch::nn::Module {
 public:
  explicit Conv3dNetImpl(const Conv3dNetOptions& options);
  torch::Tensor forward(const torch::Tensor& bev_seq);
  const Conv3dNetOptions& options() const { return options_; }

  Stpn stpn{nullptr};
  torch::nn::Conv2d head{nullptr};

 private:
  Conv3dNetOptions options_;
};
TORCH_MODULE(Conv3dNet);

}  // namespace tbp::plugins
