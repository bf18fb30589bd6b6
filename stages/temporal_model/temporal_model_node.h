// TemporalModelNode: the swappable temporal model between the BEV encoder and the heads.
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            BEV     oldest first, every frame in the present ego frame
//            MAP     the HD-map head's prior (read only when map_channels > 0)
//            STATES  0 = the present, then the future frames
//   Options  TemporalModelOptions: `impl` names a "TemporalModel" implementation (built in
//            or from a plugin, model/temporal/temporal_model.h) with its `impl_options`, so
//            an ablation is an overlay, never a rebuild.
//   Weights  model part "temporal" (the implementation's module()).
//   Concurrency: unlimited (implementations are stateless in eval mode).
#pragma once

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "model/temporal/temporal_model.h"
#include "stages/temporal_model/temporal_model_options.pb.h"

namespace tbp::stages {

// Creates and builds the implementation the options name (no seeding; see model_part.h).
StatusOr<std::unique_ptr<model::TemporalModel>> CreateTemporalModel(const TemporalModelOptions& options);

// Batched (model/batched_node.h): bev [..., T+1, C_bev, X, Y] and map_feat [..., C_map, X, Y] ->
// states [..., T'+1, C_state, X, Y].
class TemporalModelNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kBev = "BEV";
  static constexpr const char* kMap = "MAP";
  static constexpr const char* kStates = "STATES";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override;

 private:
  // bev [..., T+1, C, X, Y], map_feat [..., C_map, X, Y] (undefined without a map prior) -> states.
  StatusOr<at::Tensor> States(const at::Tensor& bev, const at::Tensor& map_feat) const;

  TemporalModelOptions options_;
  std::unique_ptr<model::TemporalModel> model_;
};

}  // namespace tbp::stages
