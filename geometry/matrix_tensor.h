// 4x4 homogeneous transforms between Eigen (the geometry code) and tensors (what the
// streams and the trainer carry). Row-major in the tensor: t[r][c] = m(r, c).
#pragma once

#include <ATen/core/Tensor.h>

#include <Eigen/Core>

namespace tbp::geometry {

// [4, 4] tensor of `type` (double by default, as the streams carry poses).
at::Tensor Matrix4dToTensor(const Eigen::Matrix4d& m, at::ScalarType type = at::kDouble);

// Any floating [4, 4] tensor to Eigen; throws c10::Error naming the shape otherwise.
Eigen::Matrix4d TensorToMatrix4d(const at::Tensor& t);

}  // namespace tbp::geometry
