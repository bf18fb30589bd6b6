// HeadsNode: the per-state decoder + heads on the temporal model's states; also forwards
// the HD map so that one sink writes every model output of a sample.
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            STATES   state 0 = the present
//            MAP      the map head's hdmap, with the states' X and Y
//            OUTPUTS  segmentation: softmax over (background, vehicle); centerness: sigmoid;
//                     offset: raw, cells to the centre; flow: raw, cells per step; hdmap: MAP's,
//                     unchanged. STATES' message (SampleRef) rides along.
//   Options  HeadsOptions (kind FIERY | TINY, in_channels = C_state, hidden, init)
//   Model    part "heads" (BevHeads, model/heads/bev_decoder.h), seeded or from --checkpoint
//   Batched  (model/batched_node.h) states [..., T'+1, C_state, X, Y] -> segmentation_logits,
//            centerness_logits, offset, flow [..., T'+1, k, X, Y] (raw, copy_present applied);
//            hdmap_logits passed through from MAP.
//   Concurrency: unlimited (the module is only read after Open).
// Example:
//   node { name: "heads" node: "HeadsNode" input_stream: "STATES:states" input_stream: "MAP:map"
//          output_stream: "OUTPUTS:outputs"
//          options { [type.googleapis.com/tbp.HeadsOptions] { kind: TINY in_channels: 32 hidden: 32 } } }
#pragma once

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "model/heads/bev_decoder.h"
#include "stages/heads/heads_options.pb.h"

namespace tbp::stages {

class HeadsNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kStates = "STATES";
  static constexpr const char* kMap = "MAP";
  static constexpr const char* kOutputs = "OUTPUTS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override;

 private:
  // states [..., T'+1, C_state, X, Y] -> the raw heads [..., T'+1, k, X, Y], copy_present applied.
  model::BevHeadOutputs Predict(const at::Tensor& states) const;

  HeadsOptions options_;
  std::shared_ptr<model::BevHeadsImpl> heads_;
};

}  // namespace tbp::stages
