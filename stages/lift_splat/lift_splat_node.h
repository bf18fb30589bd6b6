// LiftSplatNode: the 'Warp' ablation's encoder; one frame's cameras lifted and splatted
// into a BEV in that frame's OWN BEV frame (docs/model.md). The temporal buffer warps
// past BEVs into the present afterwards.
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            FRAME  one sample's cameras (decode -> backbone -> GatherNode): feat<level> of the
//                   FPN, intrinsics of the model input image, camera -> ego, ego -> global at
//                   each image time; its message, the tbp.SampleRef, whose lidar_ego_to_global
//                   defines the frame's BEV frame
//            BEV    layout "CXY"; the SampleRef rides along
//   Options  LiftSplatOptions (grid, depth bins, level, image size, init seed)
//   Weights  model part "encoder" (LiftSplat: depth_net.{weight,bias}).
//   Batched  (model/batched_node.h) the same tensors with leading axes [B, F]; each frame's BEV
//            frame from BatchContext: bev [B, F, C, X, Y].
//   Concurrency: unlimited (stateless after Open).
//   Geometry: cam_to_bev[n] = inv(YawOnly(lidar_ego_to_global)) * ego_to_global[n] *
//   sensor_to_ego[n], in float64 (CameraToBevMatrices), so each image's own ego pose is used.
// Example:
//   node { name: "bev" node: "LiftSplatNode" input_stream: "FRAME:frame" output_stream: "BEV:frame_bev"
//          options { [type.googleapis.com/tbp.LiftSplatOptions] {
//            grid { x_min: -50 x_max: 50 y_min: -50 y_max: 50 resolution: 0.5 } in_channels: 256 } } }
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>

#include <Eigen/Core>

#include "core/node.h"
#include "model/batched_node.h"
#include "model/lift_splat/lift_splat.h"
#include "proto/frame.pb.h"
#include "stages/lift_splat/lift_splat_options.pb.h"

namespace tbp::stages {

// The module configuration LiftSplatOptions describe (validated).
StatusOr<model::LiftSplatConfig> LiftSplatConfigFromOptions(const LiftSplatOptions& options);

// Camera -> a frame's BEV frame `bev_to_global` (geometry::BevFrameToGlobal), for N cameras:
// sensor_to_ego, ego_to_global [N, 4, 4] -> float32 [N, 4, 4], composed in float64.
StatusOr<at::Tensor> CameraToBevMatrices(const Eigen::Matrix4d& bev_to_global, const at::Tensor& sensor_to_ego,
                                         const at::Tensor& ego_to_global);
// The same with the BEV frame of the sample `ref` describes.
StatusOr<at::Tensor> CameraToBevMatrices(const SampleRef& ref, const at::Tensor& sensor_to_ego,
                                         const at::Tensor& ego_to_global);

class LiftSplatNode final : public Node, public model::BatchedNode {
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
  // feats [..., N, C, h, w], intrinsics [..., N, 3, 3], cam_to_bev [..., N, 4, 4] -> bev [..., C, X, Y].
  at::Tensor Encode(const at::Tensor& feats, const at::Tensor& intrinsics, const at::Tensor& cam_to_bev) const;

  LiftSplatOptions options_;
  std::shared_ptr<model::LiftSplatImpl> module_;
};

}  // namespace tbp::stages
