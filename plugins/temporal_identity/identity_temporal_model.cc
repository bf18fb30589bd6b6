// IdentityTemporalModel: the "no temporal model" baseline row: the present BEV, reduced to the
// state width by a 1x1 conv, repeated for every output time (states[t] = states[0]).
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y]
//   Names    reduce.weight, reduce.bias (checkpoint: temporal.reduce.*)
//   Options  tbp.IdentityOptions, empty (identity_options.proto).
#include <torch/torch.h>

#include "core/plugin_api.h"
#include "plugins/temporal_identity/identity_options.pb.h"
#include "stages/temporal/temporal_model.h"

namespace tbp::plugins {
namespace {

class IdentityTemporalModel final : public stages::TemporalModel {
 public:
  Status Build(const stages::TemporalShape& shape) override {
    shape_ = shape;
    module_ = std::make_shared<torch::nn::Module>("IdentityTemporalModel");
    reduce_ = module_->register_module(
        "reduce", torch::nn::Conv2d(torch::nn::Conv2dOptions(shape.bev_channels, shape.state_channels, 1)));
    return OkStatus();
  }
  std::shared_ptr<torch::nn::Module> module() override { return module_; }
  torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) override {
    TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(2) == shape_.bev_channels,
                "IdentityTemporalModel: bev_seq must be [B, T+1, ", shape_.bev_channels, ", X, Y], got ",
                bev_seq.sizes());
    const torch::Tensor present = reduce_(bev_seq.select(1, bev_seq.size(1) - 1));  // [B, C_state, X, Y]
    return present.unsqueeze(1).expand({-1, shape_.future_frames + 1, -1, -1, -1}).contiguous();
  }

 private:
  stages::TemporalShape shape_;
  std::shared_ptr<torch::nn::Module> module_;
  torch::nn::Conv2d reduce_{nullptr};
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) {
  registrar.AddImplementation({tbp::stages::kTemporalModelInterface, "IdentityTemporalModel",
                               "repeat the present state for every future time (baseline)",
                               &tbp::IdentityOptions::default_instance(),
                               [] { return std::make_unique<tbp::plugins::IdentityTemporalModel>(); }, ""});
}
