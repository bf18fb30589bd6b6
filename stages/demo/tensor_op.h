// TensorOp: the demo's swappable-implementation interface, the same pattern the temporal
// models follow: implementations register under interface "TensorOp" (built-in or from a
// plugin) and TensorOpNode picks one by name from its options.
#pragma once

#include <ATen/core/Tensor.h>

#include "core/registry.h"

namespace tbp::stages {

inline constexpr const char* kTensorOpInterface = "TensorOp";

class TensorOp : public Implementation {
 public:
  virtual at::Tensor Apply(const at::Tensor& x) const = 0;
};

}  // namespace tbp::stages
