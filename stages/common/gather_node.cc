#include "stages/common/gather_node.h"

#include <ATen/ATen.h>

#include "core/registry.h"

namespace tbp::stages {

NodeContract GatherNode::Contract() {
  return NodeContract("Stacks the tensors of every part of a fan-out into one packet.")
      .TensorInput(kParts, "", "the parts of one sample")
      .TensorOutput(kTensors, "[N]...PARTS", "one packet, every tensor stacked over the N parts")
      .Options<GatherOptions>()
      .Binding<GatherOptions>([](const GatherOptions& o) {
        // Stacked along another axis, the parts' dims move: the port then promises nothing.
        return o.stack_dim() == 0 ? ContractBinding{} : ContractBinding{{}, {{kTensors, ""}}};
      })
      .GatherParts()
      .Unlimited();
}

Status GatherNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<GatherOptions>();
  return OkStatus();
}

Status GatherNode::Process(ProcessContext& ctx) {
  const std::vector<PacketPtr>& parts = ctx.InputParts(kParts);
  Packet out = ctx.NewPacket();
  // Parts of one sample share its message (e.g. the SampleRef); keep it for what follows.
  out.message = parts.front()->message;
  for (const NamedTensor& first : parts.front()->tensors) {
    std::vector<at::Tensor> slices;
    for (const PacketPtr& part : parts) {
      const NamedTensor* t = part->Find(first.spec.name());
      TBP_RET_CHECK(t != nullptr,
                    "part " << part->meta.part() << " has no tensor '" << first.spec.name() << "' that part 0 has");
      TBP_RET_CHECK(t->tensor.sizes() == first.tensor.sizes(),
                    "tensor '" << first.spec.name() << "' has shape " << t->tensor.sizes() << " in part "
                               << part->meta.part() << " but " << first.tensor.sizes() << " in part 0");
      slices.push_back(t->tensor);
    }
    NamedTensor stacked;
    stacked.spec = first.spec;
    stacked.spec.clear_camera();
    stacked.tensor = at::stack(slices, options_.stack_dim());
    // The parts' axis gets the letter N where stack_dim put it (a negative one counts from the
    // end); a layout that does not name every axis cannot say where, and gets N in front.
    const std::string& layout = first.spec.layout();
    if (!layout.empty()) {
      const int64_t dim = options_.stack_dim();
      const bool names_every_axis = static_cast<int64_t>(layout.size()) == first.tensor.dim();
      const int64_t axis = !names_every_axis ? 0 : dim < 0 ? dim + first.tensor.dim() + 1 : dim;
      stacked.spec.set_layout(layout.substr(0, axis) + "N" + layout.substr(axis));
    }
    out.Add(std::move(stacked));
  }
  return ctx.Emit(kTensors, std::move(out));
}

StatusOr<std::vector<model::TensorBatch>> GatherNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                   const model::BatchContext&) {
  TBP_RET_CHECK(options_.stack_dim() == 0, "a batch gathers its parts along the leading axes: stack_dim "
                                               << options_.stack_dim() << " has no batched form (use 0)");
  return inputs;
}

TBP_REGISTER_NODE(GatherNode);

}  // namespace tbp::stages
