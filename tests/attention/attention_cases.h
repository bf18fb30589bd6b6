// What the MsDeformAttn test files describe a test case with: its sizes, its seeded inputs, the
// three gradients, the value map's pixel count, and the sizes the CPU and GPU suites sweep. Each file makes its own
// inputs (they mix in different special locations), so only the shapes of the data are shared.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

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

// The sizes the deformable attention's CPU and GPU tests sweep: level counts 1 to 4, down to
// 1-row and 1x1 levels.
inline const std::vector<Case>& SweptCases() {
  static const std::vector<Case> cases = {
      {{{3, 4}}, 1, 5, 1, 1, 1},                          // smallest: one of everything
      {{{4, 5}, {2, 3}}, 2, 7, 2, 3, 4},                  // two levels of different sizes
      {{{5, 7}, {3, 3}, {1, 2}}, 2, 9, 3, 4, 5},          // a 1-row level
      {{{6, 4}, {3, 2}, {2, 1}, {1, 1}}, 1, 6, 2, 2, 3},  // four levels down to 1x1
  };
  return cases;
}

inline int64_t TotalPixels(const SpatialShapes& shapes) {
  int64_t n = 0;
  for (const auto& [h, w] : shapes) n += h * w;
  return n;
}

}  // namespace tbp::model::testing
