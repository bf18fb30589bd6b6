// .npy files as tensors: the LibTorch side of core/npy.h.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>

#include "core/status.h"

namespace tbp {

// Writes `tensor` (any CPU dtype NumPy has: float16/32/64, (u)int8/16/32/64, bool) in
// C order, to a temporary name renamed when complete.
Status WriteNpy(const std::string& path, const at::Tensor& tensor);

// Reads a C-order .npy file into a tensor; errors name the file and the problem.
StatusOr<at::Tensor> ReadNpy(const std::string& path);

}  // namespace tbp
