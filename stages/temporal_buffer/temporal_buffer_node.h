// TemporalBufferNode: the history of the current scene, T+1 frames per present sample
// (docs/model.md). The backbone runs once per frame; this node only keeps handles.
//
//   Inputs   FRAME   Tensors  one whole-sample packet per frame (after the GatherNode), its
//                             message the tbp.SampleRef (required: scene_token,
//                             index_in_scene, lidar_ego_to_global = the frame's BEV pose
//                             G = YawOnly(lidar ego -> global)). Content by mode:
//                               POSESYNC  feat0..feat{L-1}, intrinsics, sensor_to_ego,
//                                         ego_to_global (any tensors; cached as they come)
//                               WARP      bev float32 [C, X, Y] in the frame's own BEV frame
//   Outputs  WINDOW  Tensors  POSESYNC: a fan-out of T+1 packets, oldest first (parts
//                             0..T), each the cached frame's tensors (shared, not copied;
//                             spec.frame_index = slot) plus
//                               bev_to_global  float64 [4, 4]  G of the PRESENT sample: the
//                                                              grid every frame projects into
//                               frame_valid    uint8 0-d       0 for a repeated slot
//                               frame_offset   int64 0-d       slot time -T .. 0
//                             WARP: one packet with
//                               bev            float32 [T+1, C, X, Y]  past maps rigidly warped
//                                              into the present BEV frame (motion
//                                              inv(G_present) * G_past), the present as is
//                               frame_valid    uint8 [T+1]
//                               bev_to_global  float64 [4, 4]  G of the present
//                             Every packet's message is the PRESENT sample's SampleRef.
//   Options  TemporalBufferOptions (mode, frames = T+1, grid and sampling for WARP)
//   Batched  (model/batched_node.h) a batch holds whole windows already, leading axes [B, F]:
//            POSESYNC adds bev_to_global [B, F, 4, 4] (each sample's present), frame_valid and
//            frame_offset [B, F]; WARP warps bev [B, F, C, X, Y] as Process does, with each
//            frame's BEV frame from BatchContext.
//   Concurrency: serial, ordered (a sequencer restores source order); Reset() at each scene
//   change clears the window.
// First frames of a scene (fewer than T+1 real frames; FrameWindow's rule): the missing
// older slots repeat the OLDEST real frame of the scene with frame_valid = 0, so frame 0
// gives [f0, f0, f0]. A gap in index_in_scene (a sample that failed upstream) or another
// scene restarts the window, so frames across a gap are never treated as adjacent.
// Example:
//   node { name: "history" node: "TemporalBufferNode"
//          input_stream: "FRAME:cam_feats" output_stream: "WINDOW:feat_window"
//          options { [type.googleapis.com/tbp.TemporalBufferOptions] { mode: POSESYNC frames: 3 } } }
//   node { name: "window" node: "GatherNode"  # stacks the T+1 parts: [T+1, N, C, h, w], ...
//          input_stream: "PARTS:feat_window" output_stream: "TENSORS:window" }
#pragma once

#include <Eigen/Core>

#include "core/node.h"
#include "geometry/bev_grid.h"
#include "model/batched_node.h"
#include "stages/temporal_buffer/frame_window.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"

namespace tbp::stages {

class TemporalBufferNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kFrame = "FRAME";
  static constexpr const char* kWindow = "WINDOW";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  Status Reset() override;
  Status Close(CloseContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;

 private:
  // What one frame keeps: its input packet (tensor handles) and its BEV pose G.
  struct CachedFrame {
    PacketPtr packet;
    Eigen::Matrix4d bev_to_global;
  };
  using Window = std::vector<WindowSlot<CachedFrame>>;

  Status EmitPoseSync(ProcessContext& ctx, const PacketPtr& present, const Window& window);
  Status EmitWarp(ProcessContext& ctx, const PacketPtr& present, const Window& window);
  // A past frame's bev [C, X, Y] rigidly warped into the present BEV frame (motion
  // inv(G_present) * G_past): the one warp of both paths.
  at::Tensor WarpToPresent(const at::Tensor& bev, const Eigen::Matrix4d& past_bev_to_global,
                           const Eigen::Matrix4d& present_inv) const;
  StatusOr<model::TensorBatch> WarpBatch(const model::TensorBatch& in, const model::BatchContext& context) const;

  TemporalBufferOptions options_;
  geometry::BevGrid grid_;
  FrameWindow<CachedFrame> window_{3};
};

}  // namespace tbp::stages
