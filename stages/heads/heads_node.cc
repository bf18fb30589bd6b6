#include "stages/heads/heads_node.h"

#include "core/input_tensor.h"
#include "core/registry.h"
#include "model/model_part.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildHeads(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const HeadsOptions*>(&message);
  TBP_RET_CHECK(options != nullptr, "heads needs tbp.HeadsOptions, got " << message.GetTypeName());
  TBP_RET_CHECK(options->in_channels() > 0,
                "HeadsOptions.in_channels must be positive, got " << options->in_channels());
  TBP_RET_CHECK(options->kind() != HeadsOptions::TINY || options->hidden() > 0,
                "HeadsOptions.hidden must be positive, got " << options->hidden());
  return model::ModulePtr(std::make_shared<model::BevHeadsImpl>(*options));
}

// [..., T, k, X, Y] -> frame 0 repeated T times.
torch::Tensor RepeatPresent(const torch::Tensor& x) { return x.narrow(-4, 0, 1).expand_as(x).contiguous(); }

model::BevHeadOutputs CopyPresent(const model::BevHeadOutputs& raw) {
  model::BevHeadOutputs out;
  out.segmentation = RepeatPresent(raw.segmentation);
  out.centerness = RepeatPresent(raw.centerness);
  out.offset = RepeatPresent(raw.offset);
  out.flow = torch::zeros_like(raw.flow);
  return out;
}

}  // namespace

NodeContract HeadsNode::Contract() {
  return NodeContract("Decoder + heads per state: segmentation, centerness, offset, flow; forwards the HD map.")
      .TensorInput(kStates, "states: compute[T'+1, C_state, X, Y]", "present first")
      .TensorInput(kMap, "hdmap: compute[n_map, X, Y]", "from MapHeadNode")
      .TensorOutput(kOutputs,
                    "segmentation: compute[T'+1, 2, X, Y]; centerness: compute[T'+1, 1, X, Y]; "
                    "offset: compute[T'+1, 2, X, Y]; flow: compute[T'+1, 2, X, Y]; hdmap: compute[n_map, X, Y]",
                    "segmentation softmax over (background, vehicle), centerness sigmoid; hdmap passed on")
      .Options<HeadsOptions>()
      .Binding<HeadsOptions>([](const HeadsOptions& o) {
        return ContractBinding{{{"C_state", o.in_channels()}}, {}};
      })
      .Unlimited();
}

Status HeadsNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<HeadsOptions>();
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module,
                       model::PrepareModelPart(ctx, "HeadsNode", options_, options_.init().seed()));
  heads_ = std::dynamic_pointer_cast<model::BevHeadsImpl>(module);
  TBP_RET_CHECK(heads_ != nullptr, "heads part is not a BevHeads");
  return OkStatus();
}

Status HeadsNode::Process(ProcessContext& ctx) {
  const PacketPtr states_in = ctx.InputPtr(kStates);
  const PacketPtr map_in = ctx.InputPtr(kMap);
  // The ports' types checked both, one X and Y for states and map.
  const at::Tensor states = states_in->Find("states")->tensor;

  // Modules take a batch axis; packets carry one sample.
  const model::BevHeadOutputs raw = Predict(states.unsqueeze(0));
  Packet out = ctx.NewPacket();
  out.message = states_in->message;
  out.Add("segmentation", torch::softmax(raw.segmentation.squeeze(0), /*dim=*/1), "TCXY");
  out.Add("centerness", torch::sigmoid(raw.centerness.squeeze(0)), "TCXY");
  out.Add("offset", raw.offset.squeeze(0), "TCXY");
  out.Add("flow", raw.flow.squeeze(0), "TCXY");
  out.Add(*map_in->Find("hdmap"));
  return ctx.Emit(kOutputs, std::move(out));
}

model::BevHeadOutputs HeadsNode::Predict(const at::Tensor& states) const {
  model::BevHeadOutputs raw = heads_->forward(model::MergeLeading(states, 4));
  for (torch::Tensor* head : {&raw.segmentation, &raw.centerness, &raw.offset, &raw.flow}) {
    *head = model::SplitLeading(*head, states, 4);
  }
  return options_.copy_present() ? CopyPresent(raw) : raw;
}

model::ModulePtr HeadsNode::PartModule() const { return heads_; }

StatusOr<std::vector<model::TensorBatch>> HeadsNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                  const model::BatchContext&) {
  // The copy is an evaluation baseline: trained through it, the future frames' losses would
  // all pull on the present frame and the flow head would get no gradient.
  TBP_RET_CHECK(!options_.copy_present(),
                "heads.copy_present is an evaluation baseline (every future frame is the "
                "present's copy); train without it and set it for tbp eval");
  const at::Tensor& states = inputs.at(0).at("states");  // the ports' types checked it and the map
  const model::BevHeadOutputs raw = Predict(states);
  model::TensorBatch out;
  out["segmentation_logits"] = raw.segmentation;
  out["centerness_logits"] = raw.centerness;
  out["offset"] = raw.offset;
  out["flow"] = raw.flow;
  if (auto map = inputs.at(1).find("hdmap_logits"); map != inputs.at(1).end()) out.insert(*map);
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(HeadsNode);
TBP_REGISTER_MODEL_PART(HeadsNode, "heads", BuildHeads);

}  // namespace tbp::stages
