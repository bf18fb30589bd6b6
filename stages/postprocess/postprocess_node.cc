#include "stages/postprocess/postprocess_node.h"

#include "core/device_transfer.h"
#include "core/input_tensor.h"
#include "core/registry.h"

namespace tbp::stages {

NodeContract PostprocessNode::Contract() {
  return NodeContract("FIERY post-processing: temporally consistent instance ids and the argmax segmentation.")
      .TensorInput(kOutputs,
                   "segmentation: float32[T, 2, X, Y]; centerness: float32[T, 1, X, Y]; offset: float32[T, 2, X, Y]; "
                   "flow: float32[T, 2, X, Y]",
                   "the heads' outputs")
      .TensorOutput(kInstances, "...OUTPUTS; instance: int32[T, X, Y]; segmentation_argmax: uint8[T, X, Y]",
                    "the input tensors plus the instance ids and the argmax segmentation")
      .Options<PostprocessOptions>()
      .Unlimited();
}

Status PostprocessNode::Open(OpenContext& ctx) {
  const PostprocessOptions& options = ctx.Options<PostprocessOptions>();
  TBP_RET_CHECK(options.nms_kernel() >= 1 && options.nms_kernel() % 2 == 1,
                "PostprocessOptions.nms_kernel must be odd and positive, got " << options.nms_kernel());
  TBP_RET_CHECK(options.max_centres() >= 1,
                "PostprocessOptions.max_centres must be positive, got " << options.max_centres());
  params_.centre_threshold = options.centre_threshold();
  params_.nms_kernel = options.nms_kernel();
  params_.max_centres = options.max_centres();
  params_.match_threshold_px = options.match_threshold_px();
  params_.future = options.future_instances() == PostprocessOptions::FLOW_WARP
                       ? eval::PostprocessParams::FutureInstances::kFlowWarp
                       : eval::PostprocessParams::FutureInstances::kPerFrame;
  return OkStatus();
}

Status PostprocessNode::Process(ProcessContext& ctx) {
  // The model's outputs come off the device here: the instance search and everything after it
  // (metrics, dumps) work on the host.
  const PacketPtr in = OnHost(ctx.InputPtr(kOutputs));
  // The port's type checked all four: float32, one T, X and Y.
  auto tensor = [&](const char* name) { return in->Find(name)->tensor; };
  const at::Tensor seg = tensor("segmentation"), centerness = tensor("centerness");
  const at::Tensor offset = tensor("offset"), flow = tensor("flow");
  for (const char* name : {"instance", "segmentation_argmax"}) {
    TBP_RET_CHECK(in->Find(name) == nullptr, "input OUTPUTS already has a tensor '" << name << "'");
  }

  const eval::PostprocessResult result = eval::Postprocess(seg, centerness, offset, flow, params_);
  Packet out = ctx.NewPacket();
  out.message = in->message;
  for (const NamedTensor& tensor : in->tensors) out.Add(tensor);
  out.Add("instance", result.instance, "TXY");
  out.Add("segmentation_argmax", result.segmentation, "TXY");
  return ctx.Emit(kInstances, std::move(out));
}

TBP_REGISTER_NODE(PostprocessNode);

}  // namespace tbp::stages
