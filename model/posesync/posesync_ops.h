// PoseSync geometry (docs/model.md), pure LibTorch, no graph:
//
//   PillarPoints        the present ego grid's pillar anchors, [D, X*Y, 3] metric (x, y, z):
//                       x_i, y_j at the BEV cell centres (row i = forward x, column j = left
//                       y, flattened q = i * Y + j, the label convention), z_k =
//                       z_min + 0.5 + k (Z - 1) / (D - 1) with Z = z_max - z_min (BEVFormer's
//                       linspace(0.5, Z - 0.5, D)).
//   ProjectionMatrices  P[t,c] = K~[t,c] * inv(E_cam[t,c]) * inv(G_ego[t,c]) * G_bev: the
//                       present BEV frame into camera c of frame t through that image's own
//                       ego pose (the "pose sync"; no BEV warp). K~ is K padded to 4x4.
//   ProjectPillars      (u', v', d) = P p; valid = d > eps, u = u' / max(d, eps) / W and
//                       v = v' / max(d, eps) / H inside (0, 1), NaN -> invalid. Returns the
//                       normalised locations [T, N, Q, D, 2] (x = u, y = v) and the hit mask
//                       [T, N, Q, D].
// G_bev must be the frame the labels use: the present LIDAR_TOP ego pose, yaw only.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <utility>

#include "geometry/bev_grid.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

struct PillarOptions {
  geometry::BevGrid grid;
  double z_min = -3.2;  // ego frame; docs/model.md (BEVFormer's lidar range moved to the ego origin)
  double z_max = 4.8;
  int anchors = 4;  // D
};

// float32 [D, X*Y, 3] on `device` (filled on the host, then moved there).
at::Tensor PillarPoints(const PillarOptions& options, c10::Device device = c10::kCPU);

// intrinsics [T, N, 3, 3], sensor_to_ego [T, N, 4, 4], ego_to_global [T, N, 4, 4] (each
// image's own ego pose), bev_to_global [4, 4] -> [T, N, 4, 4]. Computed in float64 on the
// intrinsics' device.
at::Tensor ProjectionMatrices(const at::Tensor& intrinsics, const at::Tensor& sensor_to_ego,
                              const at::Tensor& ego_to_global, const at::Tensor& bev_to_global);

// projection [T, N, 4, 4], points [D, Q, 3] -> (locations [T, N, Q, D, 2], mask [T, N, Q, D]),
// on the projection's device (points are moved there when they live elsewhere).
std::pair<at::Tensor, at::Tensor> ProjectPillars(const at::Tensor& projection, const at::Tensor& points,
                                                 int image_height, int image_width, double eps = 1e-5);

}  // namespace tbp::model
