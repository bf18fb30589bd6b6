#include "eval/postprocess/hungarian.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace tbp::eval {

std::vector<std::pair<int, int>> MinCostAssignment(const std::vector<double>& cost, int rows, int cols) {
  if (rows < 0 || cols < 0 || cost.size() != static_cast<size_t>(rows) * static_cast<size_t>(cols)) {
    throw std::invalid_argument("MinCostAssignment: cost has " + std::to_string(cost.size()) + " entries, not " +
                                std::to_string(rows) + " x " + std::to_string(cols));
  }
  for (double c : cost) {
    // An infinite or NaN cost would poison the potentials (scipy rejects NaN as well).
    if (!std::isfinite(c)) throw std::invalid_argument("MinCostAssignment: costs must be finite");
  }
  if (rows == 0 || cols == 0) return {};

  // The method needs n <= m; solve the transpose otherwise and swap the pairs back.
  const bool transposed = rows > cols;
  const int n = transposed ? cols : rows;
  const int m = transposed ? rows : cols;
  auto a = [&](int i, int j) { return transposed ? cost[j * cols + i] : cost[i * cols + j]; };

  // 1-based; column 0 is a virtual column holding the row being inserted.
  const double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);  // row and column potentials
  std::vector<int> row_of(m + 1, 0);                 // row matched to column j, 0 = free
  std::vector<int> prev(m + 1, 0);                   // previous column on the shortest path
  std::vector<double> dist(m + 1);
  std::vector<char> done(m + 1);
  for (int i = 1; i <= n; ++i) {
    row_of[0] = i;
    int j0 = 0;
    std::fill(dist.begin(), dist.end(), kInf);
    std::fill(done.begin(), done.end(), 0);
    // Grow the tree of least reduced cost until it reaches a free column.
    do {
      done[j0] = 1;
      const int i0 = row_of[j0];
      double delta = kInf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (done[j]) continue;
        const double reduced = a(i0 - 1, j - 1) - u[i0] - v[j];
        if (reduced < dist[j]) {
          dist[j] = reduced;
          prev[j] = j0;
        }
        if (dist[j] < delta) {
          delta = dist[j];
          j1 = j;
        }
      }
      // Shift the potentials so the tree's edges stay tight and the new column joins it.
      for (int j = 0; j <= m; ++j) {
        if (done[j]) {
          u[row_of[j]] += delta;
          v[j] -= delta;
        } else {
          dist[j] -= delta;
        }
      }
      j0 = j1;
    } while (row_of[j0] != 0);
    // Flip the matching along the path back to the virtual column.
    do {
      const int j1 = prev[j0];
      row_of[j0] = row_of[j1];
      j0 = j1;
    } while (j0 != 0);
  }

  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(n);
  for (int j = 1; j <= m; ++j) {
    if (row_of[j] == 0) continue;
    const int r = row_of[j] - 1, c = j - 1;
    pairs.emplace_back(transposed ? c : r, transposed ? r : c);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace tbp::eval
