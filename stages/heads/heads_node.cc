#include "stages/heads/heads_node.h"

#include "core/input_tensor.h"
#include "core/registry.h"
#include "model/model_part.h"

namespace tbp::stages {
namespace {

StatusOr<ModulePtr> BuildHeads(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const HeadsOptions*>(&message);
  TBP_RET_CHECK(options != nullptr, "heads needs tbp.HeadsOptions, got " << message.GetTypeName());
  TBP_RET_CHECK(options->in_channels() > 0,
                "HeadsOptions.in_channels must be positive, got " << options->in_channels());
  TBP_RET_CHECK(options->kind() != HeadsOptions::TINY || options->hidden() > 0,
                "HeadsOptions.hidden must be positive, got " << options->hidden());
  return ModulePtr(std::make_shared<BevHeadsImpl>(*options));
}

// [B, T, k, X, Y] -> frame 0 repeated T times.
torch::Tensor RepeatPresent(const torch::Tensor& x) { return x.narrow(1, 0, 1).expand_as(x).contiguous(); }

BevHeadOutputs CopyPresent(const BevHeadOutputs& raw) {
  BevHeadOutputs out;
  out.segmentation = RepeatPresent(raw.segmentation);
  out.centerness = RepeatPresent(raw.centerness);
  out.offset = RepeatPresent(raw.offset);
  out.flow = torch::zeros_like(raw.flow);
  return out;
}

}  // namespace

NodeContract HeadsNode::Contract() {
  return NodeContract("Decoder + heads per state: segmentation, centerness, offset, flow; forwards the HD map.")
      .Input(kStates, kTensorsType, "states [T'+1, C_state, X, Y], present first")
      .Input(kMap, kTensorsType, "hdmap [n_map, X, Y] from MapHeadNode")
      .Output(kOutputs, kTensorsType, "segmentation, centerness, offset, flow [T'+1, k, X, Y]; hdmap")
      .Options<HeadsOptions>()
      .Unlimited();
}

Status HeadsNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<HeadsOptions>();
  TBP_ASSIGN_OR_RETURN(ModulePtr module, PrepareModelPart(ctx, "HeadsNode", options_, options_.init().seed()));
  heads_ = std::dynamic_pointer_cast<BevHeadsImpl>(module);
  TBP_RET_CHECK(heads_ != nullptr, "heads part is not a BevHeads");
  return OkStatus();
}

Status HeadsNode::Process(ProcessContext& ctx) {
  const PacketPtr states_in = ctx.InputPtr(kStates);
  const PacketPtr map_in = ctx.InputPtr(kMap);
  TBP_ASSIGN_OR_RETURN(at::Tensor states, InputTensor(*states_in, kStates, "states", at::kFloat,
                                                      {{"T'+1"}, {"C_state", options_.in_channels()}, {"X"}, {"Y"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor hdmap, InputTensor(*map_in, kMap, "hdmap", at::kFloat,
                                                     {{"n_map"}, {"X", states.size(2)}, {"Y", states.size(3)}}));

  // Modules take a batch axis; packets carry one sample.
  BevHeadOutputs raw = heads_->forward(states.unsqueeze(0));
  if (options_.copy_present()) raw = CopyPresent(raw);
  Packet out = ctx.NewPacket();
  out.message = states_in->message;
  out.Add("segmentation", torch::softmax(raw.segmentation.squeeze(0), /*dim=*/1), "TCXY");
  out.Add("centerness", torch::sigmoid(raw.centerness.squeeze(0)), "TCXY");
  out.Add("offset", raw.offset.squeeze(0), "TCXY");
  out.Add("flow", raw.flow.squeeze(0), "TCXY");
  out.Add(*map_in->Find("hdmap"));
  return ctx.Emit(kOutputs, std::move(out));
}

TBP_REGISTER_NODE(HeadsNode);
TBP_REGISTER_MODEL_PART(HeadsNode, "heads", BuildHeads);

}  // namespace tbp::stages
