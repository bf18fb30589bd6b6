// Conv3dTemporalModel: the MotionNet-style row of the temporal ablation (architecture.md §6.3):
// STPN temporal 3-D convolutions over the past maps, then a one-shot head for every state.
//
//   Forward(bev_seq [B, T+1, C_bev, X, Y], map_feat ignored) -> [B, T'+1, C_state, X, Y],
//            state 0 = the present (the head's first slice; conv3d_net.h).
//   Names    stpn.*, head.* (checkpoint: temporal.stpn.*, temporal.head.*).
//   Options  tbp.Conv3dOptions (conv3d_options.proto): widths, temporal_stages,
//            valid_time_conv, min_size.
//   Concurrency: Forward keeps no state; safe from several threads in eval mode.
#include <torch/torch.h>

#include "core/plugin_api.h"
#include "plugins/temporal_conv3d/conv3d_net.h"
#include "plugins/temporal_conv3d/conv3d_options.pb.h"
#include "stages/temporal/temporal_model.h"

namespace tbp::plugins {
namespace {

class Conv3dTemporalModel final : public stages::TemporalModel {
 public:
  Status Configure(const google::protobuf::Message& options) override {
    const auto* typed = dynamic_cast<const Conv3dOptions*>(&options);
    TBP_RET_CHECK(typed != nullptr, "Conv3dTemporalModel expects tbp.Conv3dOptions, got "
                                        << options.GetDescriptor()->full_name());
    options_.CopyFrom(*typed);
    return OkStatus();
  }

  Status Build(const stages::TemporalShape& shape) override {
    TBP_ASSIGN_OR_RETURN(const Conv3dNetOptions net_options, MakeConv3dNetOptions(options_, shape));
    try {
      net_ = Conv3dNet(net_options);
    } catch (const c10::Error& e) {
      return InvalidArgumentError(StrCat() << "Conv3dTemporalModel: " << e.what_without_backtrace());
    }
    return OkStatus();
  }

  std::shared_ptr<torch::nn::Module> module() override { return net_.ptr(); }

  torch::Tensor Forward(const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) override {
    TORCH_CHECK(!net_.is_empty(), "Conv3dTemporalModel: Forward before Build");
    const auto& o = net_->options().stpn;
    TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(1) == o.time_steps && bev_seq.size(2) == o.in_channels,
                "Conv3dTemporalModel: bev_seq must be [B, ", o.time_steps, ", ", o.in_channels, ", X, Y], got ",
                bev_seq.sizes());
    return net_->forward(bev_seq);
  }

 private:
  Conv3dOptions options_;
  Conv3dNet net_{nullptr};
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) {
  registrar.AddImplementation({tbp::stages::kTemporalModelInterface, "Conv3dTemporalModel",
                               "MotionNet-style STPN: temporal 3-D convs over the past maps, one-shot head",
                               &tbp::Conv3dOptions::default_instance(),
                               [] { return std::make_unique<tbp::plugins::Conv3dTemporalModel>(); }, ""});
}
