// What both MsDeformAttn test files describe a test case with: its sizes, its seeded inputs,
// the three gradients, and the value map's pixel count. Each file makes its own inputs (they
// mix in different special locations), so only the shapes of the data are shared.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>

#include "model/attention/deformable_attention.h"

namespace tbp::model::testing {

struct Case {
  SpatialShapes shapes;
  int64_t bv, nq, hh, p, cd;
};

struct Inputs {
  at::Tensor value, loc, attn;
  SpatialShapes shapes;
};

struct Grads {
  at::Tensor value, loc, attn;
};

inline int64_t TotalPixels(const SpatialShapes& shapes) {
  int64_t n = 0;
  for (const auto& [h, w] : shapes) n += h * w;
  return n;
}

}  // namespace tbp::model::testing
