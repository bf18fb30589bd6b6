// Per-instance regression targets from instance maps (docs/evaluation.md).
//
// Centre of an instance: (nearbyint(mean row), nearbyint(mean col)) of its pixels
// (half-to-even, as torch.round). Heatmap: max over instances of exp(-|p - c|^2 / sigma^2)
// over the whole grid (sigma^2, not 2 sigma^2). Offset: c - p on the instance's pixels,
// kIgnore elsewhere. Flow at t: for instances present at t and, after warping frame t+1
// into frame t, still on the grid: (warped centre - centre at t) on the instance's pixels
// at t; kIgnore elsewhere. All in pixel units, channel 0 = rows (forward), 1 = cols (left).
#pragma once

#include <ATen/core/Tensor.h>

#include <map>
#include <utility>

namespace tbp::labels {

inline constexpr float kIgnore = 255.0f;

using Centres = std::map<int, std::pair<double, double>>;  // id -> (row, col)

// instance: int32 [rows, cols].
Centres InstanceCentres(const at::Tensor& instance);
// float32 [rows, cols].
at::Tensor CentreHeatmap(const at::Tensor& instance, const Centres& centres, double sigma);
// float32 [2, rows, cols].
at::Tensor OffsetTarget(const at::Tensor& instance, const Centres& centres);
// instance_next_in_t: frame t+1's instance map warped into frame t (int32). float32 [2, rows, cols].
at::Tensor FlowTarget(const at::Tensor& instance_t, const Centres& centres_t, const at::Tensor& instance_next_in_t);

}  // namespace tbp::labels
