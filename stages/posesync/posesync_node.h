// PoseSyncNode: one frame of the window encoded into the PRESENT BEV grid (docs/model.md).
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            FRAME  one part of TemporalBufferNode's POSESYNC window: that frame's cameras
//                   (features, calibration and poses) and bev_to_global, the PRESENT BEV frame
//            BEV    in the present grid; a GatherNode after it stacks the T+1 parts into the
//                   window's bev, oldest first; frame_valid passed on
//   Options  PoseSyncOptions. Weights: model part "encoder".
//   Batched  (model/batched_node.h) the same tensors with leading axes [B, F]: bev [B, F, C, X, Y].
//   Device   the run's: the features arrive on it and bev leaves on it; the cameras' projection
//            matrices are made on the host from the calibration and uploaded.
//   Concurrency: unlimited, so the T+1 frames of a sample (and samples in flight) spread over
//   the cores; inside one frame, each camera's sampling runs as one at::parallel_for kernel.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "proto/model_options.pb.h"
#include "stages/posesync/posesync_options.pb.h"

namespace tbp::model {
class PoseSyncEncoderImpl;
struct PoseSyncEncoderConfig;
}  // namespace tbp::model

namespace tbp::stages {

// The encoder configuration PoseSyncOptions describe (shared with the trainer).
StatusOr<model::PoseSyncEncoderConfig> EncoderConfigFromOptions(const PoseSyncOptions& options);

class PoseSyncNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kFrame = "FRAME";
  static constexpr const char* kBev = "BEV";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override;

 private:
  // feats[l] [..., N, C, h_l, w_l], intrinsics [..., N, 3, 3], sensor_to_ego and ego_to_global
  // [..., N, 4, 4], bev_to_global [..., 4, 4] -> bev [..., C, X, Y].
  at::Tensor Encode(const std::vector<at::Tensor>& feats, const at::Tensor& intrinsics, const at::Tensor& sensor_to_ego,
                    const at::Tensor& ego_to_global, const at::Tensor& bev_to_global) const;

  PoseSyncOptions options_;
  c10::Device device_{c10::DeviceType::CPU};  // the run's, where the module and pillars live
  std::shared_ptr<model::PoseSyncEncoderImpl> encoder_;
  at::Tensor pillars_;  // [D, X*Y, 3]
};

}  // namespace tbp::stages
