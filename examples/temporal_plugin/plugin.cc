// SmallConvTemporalModel: SmallConvNet (small_conv_net.h) registered as a TemporalModel. This
// file is the whole plugin glue: the adapter of the SDK (model/temporal/temporal_model_adapter.h)
// checks the options' type, turns a constructor's exception into an error and guards Forward.
#include "model/temporal/temporal_model_adapter.h"
#include "small_conv_net.h"
#include "small_conv_options.pb.h"

namespace tbp::example {
namespace {

struct SmallConvModel {
  using Options = SmallConvOptions;
  using Net = std::shared_ptr<SmallConvNetImpl>;
  static constexpr const char* kName = "SmallConvTemporalModel";
  static constexpr const char* kDoc = "example plugin: stacked past maps, 3x3 convs, every state at once";

  static StatusOr<Net> Build(const Options& options, const stages::TemporalShape& shape) {
    return std::make_shared<SmallConvNetImpl>(shape, options.hidden_channels(), options.layers());
  }
  static torch::Tensor Forward(Net& net, const torch::Tensor& bev_seq, const torch::Tensor& /*map_feat*/) {
    return net->forward(bev_seq);
  }
};

}  // namespace
}  // namespace tbp::example

TBP_PLUGIN_ENTRY(registrar) { tbp::stages::RegisterTemporalModel<tbp::example::SmallConvModel>(registrar); }
