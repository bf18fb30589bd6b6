// GruTemporalModel: the FIERY-style temporal model (architecture.md §6.2) as a TemporalModel
// plugin: FIERY's causal temporal block reduces the past to the present state, spatial-GRU
// blocks roll it T' steps forward (deterministic; see gru_temporal_net.h for the GRU input).
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y]
//   Options  tbp.GruOptions (gru_options.proto)
//   Names    gru_temporal_net.h (checkpoint: temporal.temporal.*, temporal.future_input, temporal.future.*)
#include <google/protobuf/message.h>

#include "core/plugin_api.h"
#include "plugins/temporal_gru/gru_options.pb.h"
#include "plugins/temporal_gru/gru_temporal_net.h"
#include "stages/temporal/temporal_model.h"

namespace tbp::plugins {
namespace {

class GruTemporalModel final : public stages::TemporalModel {
 public:
  Status Configure(const google::protobuf::Message& options) override {
    const auto* typed = dynamic_cast<const GruOptions*>(&options);
    TBP_RET_CHECK(typed != nullptr, "GruTemporalModel: options must be tbp.GruOptions, got "
                                        << options.GetDescriptor()->full_name());
    options_ = *typed;
    return OkStatus();
  }
  Status Build(const stages::TemporalShape& shape) override {
    TBP_ASSIGN_OR_RETURN(gru::GruNetOptions net, gru::ResolveGruNetOptions(options_, shape));
    net_ = gru::GruTemporalNet(net);
    return OkStatus();
  }
  std::shared_ptr<torch::nn::Module> module() override { return net_.ptr(); }
  torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) override {
    TORCH_CHECK(!net_.is_empty(), "GruTemporalModel: Forward before Build");
    return net_->forward(bev_seq);
  }

 private:
  GruOptions options_;
  gru::GruTemporalNet net_{nullptr};
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) {
  registrar.AddImplementation({tbp::stages::kTemporalModelInterface, "GruTemporalModel",
                               "FIERY temporal block + spatial-GRU future prediction (deterministic)",
                               &tbp::GruOptions::default_instance(),
                               [] { return std::make_unique<tbp::plugins::GruTemporalModel>(); }, ""});
}
