#include "eval/postprocess/flow_warp_instances.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

namespace tbp::eval {
namespace {

using Cell = std::pair<int64_t, int64_t>;  // (row, col)

struct MovingInstance {
  int32_t id = 0;
  std::vector<Cell> cells;    // its present cells, raster order
  double rows = 0, cols = 0;  // displacement accumulated so far, in cells
  bool gone = false;          // every cell has left the grid (or the flow was not finite)

  // The displacement is rounded once for the whole instance, so its shape moves unchanged
  // (rounding each cell's position would fold some cells together and open gaps elsewhere).
  Cell Moved(const Cell& c) const {
    return {c.first + static_cast<int64_t>(std::nearbyint(rows)),
            c.second + static_cast<int64_t>(std::nearbyint(cols))};
  }
};

}  // namespace

at::Tensor WarpInstancesByFlow(const at::Tensor& present, const at::Tensor& flow) {
  TORCH_CHECK(present.defined() && present.dim() == 2 && at::isIntegralType(present.scalar_type(), false),
              "WarpInstancesByFlow: present must be integer [X, Y], got ",
              present.defined() ? present.sizes() : at::IntArrayRef{});
  const int64_t rows = present.size(0), cols = present.size(1);
  TORCH_CHECK(flow.defined() && at::isFloatingType(flow.scalar_type()) && flow.dim() == 4 && flow.size(0) >= 1 &&
                  flow.size(1) == 2 && flow.size(2) == rows && flow.size(3) == cols,
              "WarpInstancesByFlow: flow must be floating [T, 2, ", rows, ", ", cols, "], got ", flow.sizes());
  const int64_t steps = flow.size(0), plane = rows * cols;
  const at::Tensor ids = present.to(at::kInt).contiguous();
  const at::Tensor f = flow.to(at::kFloat).contiguous();
  const int32_t* id = ids.data_ptr<int32_t>();
  const float* fl = f.data_ptr<float>();

  std::map<int32_t, MovingInstance> by_id;  // ascending ids: the smaller id claims a cell first
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) {
      const int32_t i = id[r * cols + c];
      if (i == 0) continue;
      by_id[i].id = i;
      by_id[i].cells.push_back({r, c});
    }
  }
  auto inside = [&](const Cell& p) { return p.first >= 0 && p.first < rows && p.second >= 0 && p.second < cols; };

  at::Tensor out = at::zeros({steps, rows, cols}, at::kInt);
  int32_t* o = out.data_ptr<int32_t>();
  std::copy(id, id + plane, o);
  for (int64_t t = 1; t < steps; ++t) {
    const float* flow_rows = fl + (t - 1) * 2 * plane;  // flow[t-1] moves frame t-1 to frame t
    const float* flow_cols = flow_rows + plane;
    int32_t* frame = o + t * plane;
    for (auto& [i, instance] : by_id) {
      if (instance.gone) continue;
      double sum_rows = 0, sum_cols = 0;
      int64_t n = 0;
      for (const Cell& cell : instance.cells) {  // where it is in frame t-1
        const Cell p = instance.Moved(cell);
        if (!inside(p)) continue;
        sum_rows += flow_rows[p.first * cols + p.second];
        sum_cols += flow_cols[p.first * cols + p.second];
        ++n;
      }
      const double step_rows = n > 0 ? sum_rows / static_cast<double>(n) : 0.0;
      const double step_cols = n > 0 ? sum_cols / static_cast<double>(n) : 0.0;
      // Far beyond the grid is gone too: it keeps the rounding above within int64.
      const double limit = static_cast<double>(rows + cols);
      if (n == 0 || !std::isfinite(step_rows) || !std::isfinite(step_cols) ||
          std::abs(instance.rows + step_rows) > limit || std::abs(instance.cols + step_cols) > limit) {
        instance.gone = true;
        continue;
      }
      instance.rows += step_rows;
      instance.cols += step_cols;
      for (const Cell& cell : instance.cells) {
        const Cell p = instance.Moved(cell);
        if (inside(p) && frame[p.first * cols + p.second] == 0) frame[p.first * cols + p.second] = i;
      }
    }
  }
  return out;
}

}  // namespace tbp::eval
