#include "stages/temporal_model/temporal_model_node.h"

#include "core/registry.h"
#include "geometry/bev_grid_options.h"
#include "model/model_part.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildTemporal(const google::protobuf::Message& message) {
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<model::TemporalModel> model,
                       CreateTemporalModel(dynamic_cast<const TemporalModelOptions&>(message)));
  return model->module();
}

}  // namespace

StatusOr<std::unique_ptr<model::TemporalModel>> CreateTemporalModel(const TemporalModelOptions& o) {
  TBP_ASSIGN_OR_RETURN(
      std::unique_ptr<model::TemporalModel> model,
      CreateImplementationAs<model::TemporalModel>(model::kTemporalModelInterface, o.impl(),
                                                   o.has_impl_options() ? &o.impl_options() : nullptr));
  model::TemporalShape shape;
  shape.bev_channels = o.bev_channels();
  shape.map_channels = o.map_channels();
  shape.state_channels = o.state_channels();
  shape.past_frames = o.past_frames();
  shape.future_frames = o.future_frames();
  const geometry::BevGrid grid = geometry::BevGridFrom(o.grid());
  shape.rows = grid.rows();
  shape.cols = grid.cols();
  TBP_RET_CHECK(shape.bev_channels > 0 && shape.state_channels > 0 && shape.past_frames > 0 && shape.future_frames >= 0,
                "TemporalModelOptions: bev_channels, state_channels and past_frames must be positive");
  Status built = model->Build(shape);
  if (!built.ok()) {
    return Status(built.code(), StrCat() << "TemporalModel '" << o.impl() << "': " << built.message());
  }
  TBP_RET_CHECK(model->module() != nullptr, "TemporalModel '" << o.impl() << "' built no module");
  return model;
}

NodeContract TemporalModelNode::Contract() {
  return NodeContract("Temporal model (swappable implementation): past BEV maps -> present + future states.")
      .TensorInput(kBev, "bev: compute[T+1, C_bev, X, Y]", "oldest first")
      .TensorInput(kMap, "map_feat: compute[C_map, X, Y]", "read when map_channels > 0")
      .TensorOutput(kStates, "states: compute[T'+1, C_state, X, Y]", "0 = present")
      .Options<TemporalModelOptions>()
      .Binding<TemporalModelOptions>([](const TemporalModelOptions& o) {
        ContractBinding b{{{"T+1", o.past_frames()},
                           {"C_bev", o.bev_channels()},
                           {"C_map", o.map_channels()},
                           {"T'+1", o.future_frames() + 1},
                           {"C_state", o.state_channels()}},
                          {}};
        BindGrid(o.grid(), &b);
        if (o.map_channels() <= 0) b.ports[kMap] = "";  // no map prior: nothing read
        return b;
      })
      .Unlimited();
}

Status TemporalModelNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<TemporalModelOptions>();
  const int64_t seed = options_.init().seed();
  TBP_RETURN_IF_ERROR(model::RunSeeded("temporal", seed, [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(model_, CreateTemporalModel(options_));
    return OkStatus();
  }));
  return model::LoadPartOrKeepSeeded(ctx, *model_->module(), "temporal", seed);
}

Status TemporalModelNode::Process(ProcessContext& ctx) {
  // The ports' types checked both: T+1 = past_frames, the channels, the grid.
  const at::Tensor bev = ctx.Input(kBev).Find("bev")->tensor;
  at::Tensor map_feat;
  if (options_.map_channels() > 0) map_feat = ctx.Input(kMap).Find("map_feat")->tensor;
  TBP_ASSIGN_OR_RETURN(const at::Tensor states, States(bev, map_feat));
  Packet out = ctx.NewPacket();
  out.message = ctx.Input(kBev).message;
  out.Add("states", states.contiguous(), "TCXY");
  return ctx.Emit(kStates, std::move(out));
}

StatusOr<at::Tensor> TemporalModelNode::States(const at::Tensor& bev, const at::Tensor& map_feat) const {
  const at::Tensor windows = model::MergeLeading(bev, 4);
  const torch::Tensor states =
      model_->Forward(windows, map_feat.defined() ? model::MergeLeading(map_feat, 3) : map_feat);
  const int64_t expected = options_.future_frames() + 1, samples = windows.size(0);
  TBP_RET_CHECK(states.dim() == 5 && states.size(0) == samples && states.size(1) == expected &&
                    states.size(2) == options_.state_channels(),
                "TemporalModel '" << options_.impl() << "' returned " << states.sizes() << ", expected [" << samples
                                  << ", " << expected << ", " << options_.state_channels() << ", X, Y]");
  return model::SplitLeading(states, bev, 4);
}

model::ModulePtr TemporalModelNode::PartModule() const { return model_->module(); }

StatusOr<std::vector<model::TensorBatch>> TemporalModelNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                          const model::BatchContext&) {
  const at::Tensor& bev = inputs.at(0).at("bev");  // the ports' types checked both
  at::Tensor map_feat;
  if (options_.map_channels() > 0) map_feat = inputs.at(1).at("map_feat");
  TBP_ASSIGN_OR_RETURN(at::Tensor states, States(bev, map_feat));
  model::TensorBatch out;
  out["states"] = std::move(states);
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(TemporalModelNode);
TBP_REGISTER_MODEL_PART(TemporalModelNode, "temporal", BuildTemporal);

}  // namespace tbp::stages
