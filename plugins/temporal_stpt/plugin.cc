// StptTemporalModel: the STPT temporal model (stpt.h) behind the TemporalModel interface
// (stages/temporal/temporal_model.h), registered by this plugin.
//
//   Options   tbp.StptOptions (stpt_options.proto); defaults derive from the TemporalShape.
//   Forward   bev_seq [B, T+1, C_bev, X, Y], map_feat [B, C_map, X, Y] (required when the shape
//             has map channels and map_prior is on) -> states [B, T'+1, C_state, X, Y].
//   Names     those of StptModel, under "temporal." in a checkpoint.
#include <torch/torch.h>

#include "core/plugin_api.h"
#include "plugins/temporal_stpt/stpt.h"
#include "plugins/temporal_stpt/stpt_options.pb.h"
#include "stages/temporal/temporal_model.h"

namespace tbp::plugins {
namespace {

class StptTemporalModel final : public stages::TemporalModel {
 public:
  Status Configure(const google::protobuf::Message& options) override {
    const auto* o = dynamic_cast<const StptOptions*>(&options);
    TBP_RET_CHECK(o != nullptr, "StptTemporalModel: options must be tbp.StptOptions, got "
                                    << options.GetDescriptor()->full_name());
    options_ = *o;
    return OkStatus();
  }

  Status Build(const stages::TemporalShape& shape) override {
    TBP_ASSIGN_OR_RETURN(stpt::StptConfig config, stpt::StptConfigFromOptions(options_, shape));
    try {
      model_ = std::make_shared<stpt::StptModelImpl>(config);
    } catch (const std::exception& e) {
      return InvalidArgumentError(StrCat() << "StptTemporalModel: " << e.what());
    }
    return OkStatus();
  }

  std::shared_ptr<torch::nn::Module> module() override { return model_; }

  torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& map_feat) override {
    TORCH_CHECK(model_ != nullptr, "StptTemporalModel: Forward before Build");
    return model_->forward(bev_seq, map_feat);
  }

 private:
  StptOptions options_;
  std::shared_ptr<stpt::StptModelImpl> model_;
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) {
  registrar.AddImplementation({tbp::stages::kTemporalModelInterface, "StptTemporalModel",
                               "STPT: Swin pyramid encoder, per-time queries (+ map prior), Swin cross-attention "
                               "decoder (TBP-Former)",
                               &tbp::StptOptions::default_instance(),
                               [] { return std::make_unique<tbp::plugins::StptTemporalModel>(); }, ""});
}
