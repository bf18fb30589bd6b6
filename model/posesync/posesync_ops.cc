#include "model/posesync/posesync_ops.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace tbp::model {

at::Tensor PillarPoints(const PillarOptions& o, c10::Device device) {
  TORCH_CHECK(o.anchors >= 1, "PillarPoints: anchors must be >= 1, got ", o.anchors);
  TORCH_CHECK(o.z_max - o.z_min > 1.0, "PillarPoints: z range must exceed 1 m");
  const int64_t rows = o.grid.rows(), cols = o.grid.cols(), d = o.anchors;
  at::Tensor out = at::empty({d, rows * cols, 3}, at::kFloat);  // host: filled through an accessor, moved below
  auto a = out.accessor<float, 3>();
  const double span = o.z_max - o.z_min;
  for (int64_t k = 0; k < d; ++k) {
    const double z = d == 1 ? o.z_min + span / 2 : o.z_min + 0.5 + k * (span - 1.0) / (d - 1);
    for (int64_t i = 0; i < rows; ++i) {
      for (int64_t j = 0; j < cols; ++j) {
        const int64_t q = i * cols + j;
        a[k][q][0] = static_cast<float>(o.grid.x.CellCentre(static_cast<int>(i)));
        a[k][q][1] = static_cast<float>(o.grid.y.CellCentre(static_cast<int>(j)));
        a[k][q][2] = static_cast<float>(z);
      }
    }
  }
  return out.to(device);
}

at::Tensor ProjectionMatrices(const at::Tensor& intrinsics, const at::Tensor& sensor_to_ego,
                              const at::Tensor& ego_to_global, const at::Tensor& bev_to_global) {
  TORCH_CHECK(intrinsics.dim() == 4 && intrinsics.size(2) == 3 && intrinsics.size(3) == 3,
              "ProjectionMatrices: intrinsics must be [T, N, 3, 3], got ", intrinsics.sizes());
  TORCH_CHECK(sensor_to_ego.sizes() == ego_to_global.sizes() && sensor_to_ego.dim() == 4 &&
                  sensor_to_ego.size(0) == intrinsics.size(0) && sensor_to_ego.size(1) == intrinsics.size(1) &&
                  sensor_to_ego.size(2) == 4 && sensor_to_ego.size(3) == 4,
              "ProjectionMatrices: sensor_to_ego and ego_to_global must be [T, N, 4, 4] matching intrinsics, got ",
              sensor_to_ego.sizes(), " and ", ego_to_global.sizes());
  TORCH_CHECK(bev_to_global.sizes() == at::IntArrayRef({4, 4}), "ProjectionMatrices: bev_to_global must be [4, 4]");
  at::Tensor k4 = at::zeros({intrinsics.size(0), intrinsics.size(1), 4, 4}, intrinsics.options().dtype(at::kDouble));
  k4.slice(2, 0, 3).slice(3, 0, 3).copy_(intrinsics.to(at::kDouble));
  k4.select(2, 3).select(2, 3).fill_(1.0);
  // Everything where the intrinsics are (a pose may still be on the host).
  const c10::Device device = intrinsics.device();
  const at::Tensor cam_from_ego = at::linalg_inv(sensor_to_ego.to(device, at::kDouble));
  const at::Tensor ego_from_global = at::linalg_inv(ego_to_global.to(device, at::kDouble));
  return at::matmul(at::matmul(at::matmul(k4, cam_from_ego), ego_from_global), bev_to_global.to(device, at::kDouble));
}

std::pair<at::Tensor, at::Tensor> ProjectPillars(const at::Tensor& projection, const at::Tensor& points,
                                                 int image_height, int image_width, double eps) {
  TORCH_CHECK(projection.dim() == 4 && projection.size(2) == 4 && projection.size(3) == 4,
              "ProjectPillars: projection must be [T, N, 4, 4], got ", projection.sizes());
  TORCH_CHECK(points.dim() == 3 && points.size(2) == 3, "ProjectPillars: points must be [D, Q, 3], got ",
              points.sizes());
  TORCH_CHECK(image_height > 0 && image_width > 0, "ProjectPillars: image size must be positive");
  const int64_t d = points.size(0), q = points.size(1);
  // Homogeneous points [Q, D, 4] so the result comes out as [T, N, Q, D, 4].
  const at::Tensor points_here = points.to(projection.device(), at::kDouble);
  at::Tensor p = at::cat({points_here, at::ones({d, q, 1}, points_here.options())}, -1).transpose(0, 1);
  at::Tensor cam = at::matmul(projection.to(at::kDouble).unsqueeze(2).unsqueeze(2), p.unsqueeze(-1)).squeeze(-1);
  at::Tensor depth = cam.select(-1, 2);
  at::Tensor safe = at::clamp_min(depth, eps);
  at::Tensor u = cam.select(-1, 0) / safe / image_width;
  at::Tensor v = cam.select(-1, 1) / safe / image_height;
  at::Tensor mask = depth.gt(eps) & u.gt(0) & u.lt(1) & v.gt(0) & v.lt(1);
  mask = mask & u.isfinite() & v.isfinite();  // NaN compares false above; be explicit
  at::Tensor locations = at::stack({u, v}, -1).to(points.scalar_type());
  return {locations, mask};
}

}  // namespace tbp::model
