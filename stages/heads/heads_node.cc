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

// [..., T, k, X, Y] -> frame 0 repeated T times.
torch::Tensor RepeatPresent(const torch::Tensor& x) { return x.narrow(-4, 0, 1).expand_as(x).contiguous(); }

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
  const BevHeadOutputs raw = Predict(states.unsqueeze(0));
  Packet out = ctx.NewPacket();
  out.message = states_in->message;
  out.Add("segmentation", torch::softmax(raw.segmentation.squeeze(0), /*dim=*/1), "TCXY");
  out.Add("centerness", torch::sigmoid(raw.centerness.squeeze(0)), "TCXY");
  out.Add("offset", raw.offset.squeeze(0), "TCXY");
  out.Add("flow", raw.flow.squeeze(0), "TCXY");
  out.Add(*map_in->Find("hdmap"));
  return ctx.Emit(kOutputs, std::move(out));
}

BevHeadOutputs HeadsNode::Predict(const at::Tensor& states) const {
  BevHeadOutputs raw = heads_->forward(MergeLeading(states, 4));
  for (torch::Tensor* head : {&raw.segmentation, &raw.centerness, &raw.offset, &raw.flow}) {
    *head = SplitLeading(*head, states, 4);
  }
  return options_.copy_present() ? CopyPresent(raw) : raw;
}

ModulePtr HeadsNode::PartModule() const { return heads_; }

StatusOr<std::vector<TensorBatch>> HeadsNode::ForwardBatch(const std::vector<TensorBatch>& inputs,
                                                           const BatchContext&) {
  // The copy is an evaluation baseline: trained through it, the future frames' losses would
  // all pull on the present frame and the flow head would get no gradient.
  TBP_RET_CHECK(!options_.copy_present(),
                "heads.copy_present is an evaluation baseline (every future frame is the "
                "present's copy); train without it and set it for tbp eval");
  TBP_ASSIGN_OR_RETURN(
      const at::Tensor states,
      BatchInput(inputs.at(0), kStates, "states", {{"T'+1"}, {"C_state", options_.in_channels()}, {"X"}, {"Y"}}));
  const BevHeadOutputs raw = Predict(states);
  TensorBatch out;
  out["segmentation_logits"] = raw.segmentation;
  out["centerness_logits"] = raw.centerness;
  out["offset"] = raw.offset;
  out["flow"] = raw.flow;
  if (auto map = inputs.at(1).find("hdmap_logits"); map != inputs.at(1).end()) {
    TBP_RET_CHECK(
        map->second.dim() >= 2 && map->second.size(-2) == states.size(-2) && map->second.size(-1) == states.size(-1),
        "input " << kMap << ": 'hdmap_logits' " << map->second.sizes() << " is not on the grid of 'states' "
                 << states.sizes());
    out.insert(*map);
  }
  return std::vector<TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(HeadsNode);
TBP_REGISTER_MODEL_PART(HeadsNode, "heads", BuildHeads);

}  // namespace tbp::stages
