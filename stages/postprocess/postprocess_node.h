// PostprocessNode: the heads' outputs of one sample -> temporally consistent instance ids
// and the argmax segmentation (docs/evaluation.md; eval/postprocess/instance_postprocess.h).
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            OUTPUTS    the heads': segmentation softmax or logits, centerness sigmoid, offset
//                       and flow in pixels (channel 0 = rows); anything else (hdmap) passes on
//            INSTANCES  every input tensor, unchanged and in order, then instance (consistent
//                       ids, 0 = background) and segmentation_argmax; the SampleRef rides along
//   Options  PostprocessOptions (centre_threshold, nms_kernel, max_centres, match_threshold_px,
//            future_instances: FIERY's PER_FRAME, or FLOW_WARP of the present instances)
//   Concurrency: unlimited (stateless; the temporal pass runs within one sample's T frames).
//   An input that already has "instance" or "segmentation_argmax" fails the sample.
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
