#include "bev_residual_node.h"

#include "model/model_part.h"

namespace tbp::example {
StatusOr<model::ModulePtr> BuildBevResidualBlock(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const BevResidualOptions*>(&message);
  TBP_RET_CHECK(options != nullptr, "bev_residual needs tbp.example.BevResidualOptions, got " << message.GetTypeName());
  TBP_RET_CHECK(options->channels() > 0 && options->hidden_channels() > 0,
                "BevResidualOptions channels and hidden_channels must be positive, got "
                    << options->channels() << " and " << options->hidden_channels());
  return model::ModulePtr(std::make_shared<BevResidualBlockImpl>(options->channels(), options->hidden_channels()));
}

NodeContract BevResidualNode::Contract() {
  return NodeContract(
             "example plugin: a residual 3x3 conv block on every frame of a BEV window (model part "
             "bev_residual)")
      .TensorInput(kBev, "bev: compute[T+1, C, X, Y]", "oldest first")
      .TensorOutput(kBev, "bev: compute[T+1, C, X, Y]; ...BEV", "each frame refined; the rest rides along")
      .Options<BevResidualOptions>()
      .Binding<BevResidualOptions>([](const BevResidualOptions& o) {
        return ContractBinding{{{"C", o.channels()}}, {}};
      })
      .Unlimited();
}

Status BevResidualNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<BevResidualOptions>();
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module, model::PrepareModelPart(ctx, kType, options_, options_.init().seed()));
  block_ = std::dynamic_pointer_cast<BevResidualBlockImpl>(module);
  TBP_RET_CHECK(block_ != nullptr, kPart << " part is not a BevResidualBlock");
  return OkStatus();
}

at::Tensor BevResidualNode::Refine(const at::Tensor& bev) const {
  // The frames are independent here: fold them (and any batch axes) into the conv's batch.
  return model::SplitLeading(block_->forward(model::MergeLeading(bev, 3)), bev, 3);
}

Status BevResidualNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kBev);
  const at::Tensor refined = Refine(in->Find("bev")->tensor);  // the port's type checked it
  Packet packet = ctx.NewPacket();
  packet.message = in->message;
  for (NamedTensor entry : in->tensors) {
    if (entry.spec.name() == "bev") entry.tensor = refined;
    packet.Add(std::move(entry));
  }
  return ctx.Emit(kBev, std::move(packet));
}

StatusOr<std::vector<model::TensorBatch>> BevResidualNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                        const model::BatchContext&) {
  model::TensorBatch out = inputs.at(0);
  out["bev"] = Refine(out.at("bev"));  // the trainer checked it against the port's type
  return std::vector<model::TensorBatch>{std::move(out)};
}

}  // namespace tbp::example
