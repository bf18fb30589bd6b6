// IdentityTemporalModel: the "no temporal model" baseline (identity_net.h) as a TemporalModel
// plugin. The smallest temporal plugin, and the one to copy: a network, its options message,
// and this registration.
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y]
//   Options  tbp.IdentityOptions, empty (identity_options.proto).
#include "model/temporal/temporal_model_adapter.h"
#include "plugins/temporal_identity/identity_net.h"
#include "plugins/temporal_identity/identity_options.pb.h"

namespace tbp::plugins {
namespace {

struct IdentityModel {
  using Options = IdentityOptions;
  using Net = std::shared_ptr<IdentityNetImpl>;
  static constexpr const char* kName = "IdentityTemporalModel";
  static constexpr const char* kDoc = "repeat the present state for every future time (baseline)";

  static StatusOr<Net> Build(const Options& /*options*/, const model::TemporalShape& shape) {
    return std::make_shared<IdentityNetImpl>(shape);
  }
  static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) {
    return net->forward(bev_seq);
  }
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) { tbp::model::RegisterTemporalModel<tbp::plugins::IdentityModel>(registrar); }
