// GruTemporalModel: the FIERY-style temporal model as a TemporalModel plugin: FIERY's causal
// temporal block reduces the past to the present state, spatial-GRU blocks roll it T' steps
// forward (deterministic; see gru_temporal_net.h for the GRU input).
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y]
//   Options  tbp.GruOptions (gru_options.proto)
//   Names    gru_temporal_net.h (checkpoint: temporal.temporal.*, temporal.future_input, temporal.future.*)
#include "model/temporal/temporal_model_adapter.h"
#include "plugins/temporal_gru/gru_options.pb.h"
#include "plugins/temporal_gru/gru_temporal_net.h"

namespace tbp::plugins {
namespace {

struct GruModel {
  using Options = GruOptions;
  using Net = gru::GruTemporalNet;
  static constexpr const char* kName = "GruTemporalModel";
  static constexpr const char* kDoc = "FIERY temporal block + spatial-GRU future prediction (deterministic)";

  static StatusOr<Net> Build(const Options& options, const model::TemporalShape& shape) {
    TBP_ASSIGN_OR_RETURN(gru::GruNetOptions net, gru::GruNetConfigFromOptions(options, shape));
    return Net(net);
  }
  static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) {
    return net->forward(bev_seq);
  }
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) { tbp::model::RegisterTemporalModel<tbp::plugins::GruModel>(registrar); }
