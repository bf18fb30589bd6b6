// PostprocessNode: the heads' outputs of one sample -> temporally consistent instance ids
// and the argmax segmentation (docs/evaluation.md; eval/postprocess/instance_postprocess.h).
//
//   Inputs   OUTPUTS    Tensors  segmentation  float32 [T, 2, X, Y]  softmax or logits (HeadsNode)
//                                centerness    float32 [T, 1, X, Y]  sigmoid
//                                offset        float32 [T, 2, X, Y]  pixels, channel 0 = rows
//                                flow          float32 [T, 2, X, Y]  pixels, channel 0 = rows
//                                anything else (e.g. hdmap) passes through
//   Outputs  INSTANCES  Tensors  every input tensor, unchanged and in order, then
//                                instance             int32 [T, X, Y]  consistent ids, 0 = background
//                                segmentation_argmax  uint8 [T, X, Y]  argmax over the classes
//                       the input's message (SampleRef) rides along
//   Options  PostprocessOptions (centre_threshold, nms_kernel, max_centres, match_threshold_px,
//            future_instances: FIERY's PER_FRAME, or FLOW_WARP of the present instances)
//   Concurrency: unlimited (stateless; the temporal pass runs within one sample's T frames).
//   A missing or mis-shaped tensor, or an input that already has "instance" or
//   "segmentation_argmax", fails the sample with the tensor's name.
// A TensorDumpNode after it writes instance.npy and segmentation_argmax.npy next to the raw
// outputs (the file name is the tensor name).
// Example:
//   node { name: "postprocess" node: "PostprocessNode" input_stream: "OUTPUTS:outputs"
//          output_stream: "INSTANCES:instances" }
#pragma once

#include "core/node.h"
#include "eval/postprocess/instance_postprocess.h"
#include "stages/postprocess/postprocess_options.pb.h"

namespace tbp::stages {

class PostprocessNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kOutputs = "OUTPUTS";
  static constexpr const char* kInstances = "INSTANCES";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  eval::PostprocessParams params_;
};

}  // namespace tbp::stages
