// Conv3dTemporalModel: the MotionNet-style row of the temporal ablation: STPN temporal 3-D
// convolutions over the past maps, then a one-shot head for every state.
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y],
//            state 0 = the present (the head's first slice; conv3d_net.h).
//   Names    stpn.*, head.* (checkpoint: temporal.stpn.*, temporal.head.*).
//   Options  tbp.Conv3dOptions (conv3d_options.proto): widths, temporal_stages,
//            valid_time_conv, min_size.
//   Concurrency: Forward keeps no state; safe from several threads in eval mode.
#include "model/temporal/temporal_model_adapter.h"
#include "plugins/temporal_conv3d/conv3d_net.h"
#include "plugins/temporal_conv3d/conv3d_options.pb.h"

namespace tbp::plugins {
namespace {

struct Conv3dModel {
  using Options = Conv3dOptions;
  using Net = Conv3dNet;
  static constexpr const char* kName = "Conv3dTemporalModel";
  static constexpr const char* kDoc = "MotionNet-style STPN: temporal 3-D convs over the past maps, one-shot head";

  static StatusOr<Net> Build(const Options& options, const model::TemporalShape& shape) {
    TBP_ASSIGN_OR_RETURN(const Conv3dNetOptions net_options, Conv3dNetConfigFromOptions(options, shape));
    return Net(net_options);
  }
  static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) {
    const auto& o = net->options().stpn;
    TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(1) == o.time_steps && bev_seq.size(2) == o.in_channels,
                "Conv3dTemporalModel: bev_seq must be [B, ", o.time_steps, ", ", o.in_channels, ", X, Y], got ",
                bev_seq.sizes());
    return net->forward(bev_seq);
  }
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) { tbp::model::RegisterTemporalModel<tbp::plugins::Conv3dModel>(registrar); }
