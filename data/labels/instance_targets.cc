#include "data/labels/instance_targets.h"

#include <ATen/ATen.h>

#include <cmath>

namespace tbp::labels {

Centres InstanceCentres(const at::Tensor& instance) {
  const at::Tensor map = instance.to(at::kInt).contiguous();
  const int64_t rows = map.size(0), cols = map.size(1);
  const int32_t* p = map.data_ptr<int32_t>();
  std::map<int, std::array<double, 3>> sums;  // id -> row sum, col sum, count
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) {
      const int id = p[r * cols + c];
      if (id == 0) continue;
      auto& s = sums[id];
      s[0] += r;
      s[1] += c;
      s[2] += 1;
    }
  }
  Centres centres;
  for (const auto& [id, s] : sums) {
    centres[id] = {std::nearbyint(s[0] / s[2]), std::nearbyint(s[1] / s[2])};
  }
  return centres;
}

at::Tensor CentreHeatmap(const at::Tensor& instance, const Centres& centres, double sigma) {
  const int64_t rows = instance.size(0), cols = instance.size(1);
  at::Tensor heat = at::zeros({rows, cols}, at::kFloat);
  float* h = heat.data_ptr<float>();
  const double s2 = sigma * sigma;
  for (const auto& [id, c] : centres) {
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t k = 0; k < cols; ++k) {
        const double d2 = (r - c.first) * (r - c.first) + (k - c.second) * (k - c.second);
        h[r * cols + k] = std::max(h[r * cols + k], static_cast<float>(std::exp(-d2 / s2)));
      }
    }
  }
  return heat;
}

at::Tensor OffsetTarget(const at::Tensor& instance, const Centres& centres) {
  const at::Tensor map = instance.to(at::kInt).contiguous();
  const int64_t rows = map.size(0), cols = map.size(1);
  at::Tensor offset = at::full({2, rows, cols}, kIgnore, at::kFloat);
  float* o = offset.data_ptr<float>();
  const int32_t* p = map.data_ptr<int32_t>();
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) {
      const int id = p[r * cols + c];
      if (id == 0) continue;
      const auto& centre = centres.at(id);
      o[r * cols + c] = static_cast<float>(centre.first - r);
      o[rows * cols + r * cols + c] = static_cast<float>(centre.second - c);
    }
  }
  return offset;
}

at::Tensor FlowTarget(const at::Tensor& instance_t, const Centres& centres_t, const at::Tensor& instance_next_in_t) {
  const at::Tensor map = instance_t.to(at::kInt).contiguous();
  const int64_t rows = map.size(0), cols = map.size(1);
  const Centres next = InstanceCentres(instance_next_in_t);
  at::Tensor flow = at::full({2, rows, cols}, kIgnore, at::kFloat);
  float* f = flow.data_ptr<float>();
  const int32_t* p = map.data_ptr<int32_t>();
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) {
      const int id = p[r * cols + c];
      if (id == 0) continue;
      auto it = next.find(id);
      if (it == next.end()) continue;  // gone at t+1 or warped off the grid
      const auto& now = centres_t.at(id);
      f[r * cols + c] = static_cast<float>(it->second.first - now.first);
      f[rows * cols + r * cols + c] = static_cast<float>(it->second.second - now.second);
    }
  }
  return flow;
}

}  // namespace tbp::labels
