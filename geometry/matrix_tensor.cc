#include "geometry/matrix_tensor.h"

#include <ATen/ATen.h>

namespace tbp::geometry {

at::Tensor Matrix4dToTensor(const Eigen::Matrix4d& m, at::ScalarType type) {
  at::Tensor out = at::empty({4, 4}, at::kDouble);
  double* p = out.data_ptr<double>();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) p[r * 4 + c] = m(r, c);
  }
  return out.to(type);
}

Eigen::Matrix4d TensorToMatrix4d(const at::Tensor& t) {
  TORCH_CHECK(t.dim() == 2 && t.size(0) == 4 && t.size(1) == 4, "TensorToMatrix4d: expected a [4, 4] tensor, got ",
              t.sizes());
  const at::Tensor d = t.to(at::kDouble).contiguous();
  const double* p = d.data_ptr<double>();
  Eigen::Matrix4d out;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out(r, c) = p[r * 4 + c];
  }
  return out;
}

}  // namespace tbp::geometry
