// NumPy .npy files (format version 1.0 written, 1.0/2.0 read), so that outputs and labels
// open with numpy.load and tests can read golden arrays written by Python.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>

#include "core/status.h"

namespace tbp {

// Writes `tensor` (any CPU dtype NumPy has: float16/32/64, (u)int8/16/32/64, bool) in
// C order. The file is written to a temporary name and renamed, so readers never see a
// partial file.
Status WriteNpy(const std::string& path, const at::Tensor& tensor);

// Reads a C-order .npy file into a tensor; errors name the file and the problem.
StatusOr<at::Tensor> ReadNpy(const std::string& path);

}  // namespace tbp
