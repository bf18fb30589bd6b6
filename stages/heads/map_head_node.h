// MapHeadNode: the HD-map head on the present BEV frame; its trunk gives the map prior.
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            BEV  oldest first, all in the present ego frame; only the LAST (present) frame is used
//            MAP  map_feat: the prior for the temporal model; hdmap: sigmoid of the map logits
//                 (independent layers: drivable area, lane). The input's SampleRef rides along.
//   Options  MapHeadOptions (in_channels = C_bev, channels = C_map, classes = n_map, init)
//   Model    part "map_head" (HdMapHead, model/heads/bev_decoder.h), seeded or from --checkpoint
//   Batched  (model/batched_node.h) bev [..., T+1, C_bev, X, Y] -> map_feat [..., C_map, X, Y] and
//            hdmap_logits [..., n_map, X, Y] (the logits of hdmap).
//   Concurrency: unlimited (the module is only read after Open).
// Example:
//   node { name: "map" node: "MapHeadNode" input_stream: "BEV:bev_seq" output_stream: "MAP:map"
//          options { [type.googleapis.com/tbp.MapHeadOptions] { in_channels: 32 channels: 32 } } }
#pragma once

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "model/heads/bev_decoder.h"
#include "stages/heads/heads_options.pb.h"

namespace tbp::stages {

class MapHeadNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kBev = "BEV";
  static constexpr const char* kMap = "MAP";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override;

 private:
  // bev [..., T+1, C_bev, X, Y] -> map_feat and logits of its present (last) frame, [..., *, X, Y].
  model::HdMapOutputs Predict(const at::Tensor& bev) const;

  MapHeadOptions options_;
  std::shared_ptr<model::HdMapHeadImpl> head_;
};

}  // namespace tbp::stages
