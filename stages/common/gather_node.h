// GatherNode: merges a fan-out back into one packet per sample.
//
//   Inputs   PARTS   Tensors   the n parts of a sample (e.g. one per camera), any order
//   Outputs  TENSORS Tensors   one packet: each tensor name stacked over the parts, in
//                              part order, along a new axis `stack_dim`; part 0's message
//                              (e.g. the SampleRef) rides along
//   Options  GatherOptions
//   Batched  (model/batched_node.h) the identity: a batch's tensors carry the fan-out's axis
//            in front already (stack_dim 0 only).
//   Concurrency: unlimited (the runtime collects the parts; GatherParts()).
// Example:
//   node { name: "gather" node: "GatherNode"
//          input_stream: "PARTS:per_camera" output_stream: "TENSORS:all_cameras" }
#pragma once

#include "core/node.h"
#include "model/batched_node.h"
#include "stages/common/common_options.pb.h"

namespace tbp::stages {

class GatherNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kParts = "PARTS";
  static constexpr const char* kTensors = "TENSORS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;

 private:
  GatherOptions options_;
};

}  // namespace tbp::stages
