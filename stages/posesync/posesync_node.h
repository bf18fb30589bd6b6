// PoseSyncNode: one frame of the window encoded into the PRESENT BEV grid (docs/model.md).
//
//   Inputs   FRAME  Tensors  one part of TemporalBufferNode's POSESYNC window: feat0..feat{L-1}
//                            float32 [N, C, h_l, w_l], intrinsics [N, 3, 3], sensor_to_ego
//                            [N, 4, 4], ego_to_global [N, 4, 4] (that frame's cameras and
//                            poses), bev_to_global float64 [4, 4] (the present BEV frame),
//                            frame_valid 0-d
//   Outputs  BEV    Tensors  bev float32 [C, X, Y] and frame_valid; a GatherNode after it
//                            stacks the T+1 parts into bev [T+1, C, X, Y], oldest first.
//   Work     P[c] = K~ inv(E_cam) inv(G_ego) G_bev per camera; pillar anchors of the present
//            grid projected through it (hit masks: in front of the camera and inside the
//            image); then PoseSyncEncoder. The pose chain puts every past frame in the present
//            grid in one step: no BEV warp.
//   Options  PoseSyncOptions. Weights: model part "encoder".
//   Batched  (model/batched_node.h) the same tensors with leading axes [B, F]: bev [B, F, C, X, Y].
//   Concurrency: unlimited, so the T+1 frames of a sample (and samples in flight) spread over
//   the cores; inside one frame, each camera's sampling runs as one at::parallel_for kernel.
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "proto/model_options.pb.h"
#include "stages/posesync/posesync_options.pb.h"

namespace tbp::stages {

class PoseSyncEncoderImpl;
struct PoseSyncEncoderConfig;

// The encoder configuration PoseSyncOptions describe (shared with the trainer).
StatusOr<PoseSyncEncoderConfig> EncoderConfigFrom(const PoseSyncOptions& options);

class PoseSyncNode final : public Node, public BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kFrame = "FRAME";
  static constexpr const char* kBev = "BEV";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<TensorBatch>> ForwardBatch(const std::vector<TensorBatch>& inputs,
                                                  const BatchContext& context) override;
  ModulePtr PartModule() const override;

 private:
  // feats[l] [..., N, C, h_l, w_l], intrinsics [..., N, 3, 3], sensor_to_ego and ego_to_global
  // [..., N, 4, 4], bev_to_global [..., 4, 4] -> bev [..., C, X, Y].
  at::Tensor Encode(const std::vector<at::Tensor>& feats, const at::Tensor& intrinsics, const at::Tensor& sensor_to_ego,
                    const at::Tensor& ego_to_global, const at::Tensor& bev_to_global) const;

  PoseSyncOptions options_;
  std::shared_ptr<PoseSyncEncoderImpl> encoder_;
  at::Tensor pillars_;  // [D, X*Y, 3]
};

}  // namespace tbp::stages
