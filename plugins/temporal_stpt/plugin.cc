// StptTemporalModel: the STPT temporal model (stpt.h) behind the TemporalModel interface
// (model/temporal/temporal_model.h), registered by this plugin.
//
//   Options   tbp.StptOptions (stpt_options.proto); defaults derive from the TemporalShape.
//   Forward   bev_seq [B, T+1, C_bev, X, Y], map_feat [B, C_map, X, Y] (required when the shape
//             has map channels and map_prior is on) -> states [B, T'+1, C_state, X, Y].
//   Names     those of StptModel, under "temporal." in a checkpoint.
#include "model/temporal/temporal_model_adapter.h"
#include "plugins/temporal_stpt/stpt.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"

namespace tbp::plugins {
namespace {

struct StptModel {
  using Options = StptOptions;
  using Net = std::shared_ptr<stpt::StptModelImpl>;
  static constexpr const char* kName = "StptTemporalModel";
  static constexpr const char* kDoc =
      "STPT: Swin pyramid encoder, per-time queries (+ map prior), Swin cross-attention decoder (TBP-Former)";

  static StatusOr<Net> Build(const Options& options, const model::TemporalShape& shape) {
    TBP_ASSIGN_OR_RETURN(stpt::StptConfig config, stpt::StptConfigFromOptions(options, shape));
    return std::make_shared<stpt::StptModelImpl>(config);
  }
  static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& map_feat) {
    return net->forward(bev_seq, map_feat);
  }
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) { tbp::model::RegisterTemporalModel<tbp::plugins::StptModel>(registrar); }
