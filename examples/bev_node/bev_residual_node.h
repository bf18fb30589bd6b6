// BevResidualNode: a residual conv block (residual_block.h) on every frame of a BEV window,
// between the BEV encoder and what reads its maps (the map head, the temporal model).
//
//   Inputs   BEV  bev: compute[T+1, C, X, Y]  the window's BEV maps, oldest first
//   Outputs  BEV  bev: compute[T+1, C, X, Y]; ...BEV  each frame refined; every other tensor of
//                 the input and its message (SampleRef) ride along unchanged
//   Options  tbp.example.BevResidualOptions (channels = C, hidden_channels, init)
//   Model    part "bev_residual" (checkpoint prefix), seeded from init.seed or loaded from
//            the run's --checkpoint, as the built-in parts are
//   Batched  (model/batched_node.h) bev [..., T+1, C, X, Y] -> bev of the same shape; so
//            `tbp train` trains the block with the rest of the graph's model.
//   Concurrency: unlimited (the module is only read after Open). The ports' types (C from
//   the options) are checked when the graph is built and on every packet, before Process.
// Example (the whole overlay: bev_residual.pbtxt):
//   node { name: "bev_residual" type: "BevResidualNode" input_stream: "BEV:bev_seq"
//          output_stream: "BEV:bev_refined"
//          options { [type.googleapis.com/tbp.example.BevResidualOptions] { channels: 32 } } }
#pragma once

#include <memory>

#include "bev_residual_options.pb.h"
#include "core/node.h"
#include "model/batched_node.h"
#include "residual_block.h"

namespace tbp::example {

class BevResidualNode final : public Node, public model::BatchedNode {
 public:
  static constexpr const char* kType = "BevResidualNode";
  static constexpr const char* kPart = "bev_residual";
  static constexpr const char* kBev = "BEV";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override { return block_; }

 private:
  // bev [..., T+1, C, X, Y] -> the same, each frame through the block.
  at::Tensor Refine(const at::Tensor& bev) const;

  BevResidualOptions options_;
  std::shared_ptr<BevResidualBlockImpl> block_;
};

// The part's builder (model/model_part.h): the block for a BevResidualOptions message.
StatusOr<model::ModulePtr> BuildBevResidualBlock(const google::protobuf::Message& options);

}  // namespace tbp::example
