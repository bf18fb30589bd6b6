#include "stages/heads/map_head_node.h"

#include "core/registry.h"
#include "model/model_part.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildMapHead(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const MapHeadOptions*>(&message);
  TBP_RET_CHECK(options != nullptr, "map_head needs tbp.MapHeadOptions, got " << message.GetTypeName());
  TBP_RET_CHECK(options->in_channels() > 0 && options->channels() > 0 && options->classes() > 0,
                "MapHeadOptions in_channels, channels and classes must be positive, got "
                    << options->in_channels() << ", " << options->channels() << ", " << options->classes());
  return model::ModulePtr(std::make_shared<model::HdMapHeadImpl>(*options));
}

}  // namespace

NodeContract MapHeadNode::Contract() {
  return NodeContract("HD-map head on the present BEV frame: the map prior and drivable/lane probabilities.")
      .TensorInput(kBev, "bev: compute[T+1, C_bev, X, Y]", "present last")
      .TensorOutput(kMap, "map_feat: compute[C_map, X, Y]; hdmap: compute[n_map, X, Y]", "hdmap: sigmoid")
      .Options<MapHeadOptions>()
      .Binding<MapHeadOptions>([](const MapHeadOptions& o) {
        return ContractBinding{{{"C_bev", o.in_channels()}, {"C_map", o.channels()}, {"n_map", o.classes()}}, {}};
      })
      .Unlimited();
}

Status MapHeadNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<MapHeadOptions>();
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module,
                       model::PrepareModelPart(ctx, "MapHeadNode", options_, options_.init().seed()));
  head_ = std::dynamic_pointer_cast<model::HdMapHeadImpl>(module);
  TBP_RET_CHECK(head_ != nullptr, "map_head part is not an HdMapHead");
  return OkStatus();
}

Status MapHeadNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kBev);
  const model::HdMapOutputs out = Predict(in->Find("bev")->tensor);  // the port's type checked it
  Packet packet = ctx.NewPacket();
  packet.message = in->message;
  packet.Add("map_feat", out.map_feat, "CXY");
  packet.Add("hdmap", torch::sigmoid(out.logits), "CXY");
  return ctx.Emit(kMap, std::move(packet));
}

model::HdMapOutputs MapHeadNode::Predict(const at::Tensor& bev) const {
  // The map describes the present, so only the last frame feeds it.
  const at::Tensor present = bev.select(-4, bev.size(-4) - 1);
  model::HdMapOutputs out = head_->forward(model::MergeLeading(present, 3));
  out.map_feat = model::SplitLeading(out.map_feat, present, 3);
  out.logits = model::SplitLeading(out.logits, present, 3);
  return out;
}

model::ModulePtr MapHeadNode::PartModule() const { return head_; }

StatusOr<std::vector<model::TensorBatch>> MapHeadNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                    const model::BatchContext&) {
  const model::HdMapOutputs predicted = Predict(inputs.at(0).at("bev"));  // the port's type checked it
  model::TensorBatch out;
  out["map_feat"] = predicted.map_feat;
  out["hdmap_logits"] = predicted.logits;
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(MapHeadNode);
TBP_REGISTER_MODEL_PART(MapHeadNode, "map_head", BuildMapHead);

}  // namespace tbp::stages
