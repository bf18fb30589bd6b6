// Rectangular minimum-cost assignment: the Hungarian method in its shortest-augmenting-path
// form with row and column potentials (the family of Jonker-Volgenant and of scipy's
// linear_sum_assignment, which FIERY's temporal matching calls; docs/evaluation.md).
//
// Each row is added in turn and an augmenting path of least reduced cost is grown from it
// (Dijkstra over the columns); the potentials keep every reduced cost >= 0, so the
// assignment stays optimal after each step. O(n^2 m) for n = min(rows, cols), m = max;
// K <= 100 centres per frame makes this a few milliseconds at worst.
#pragma once

#include <utility>
#include <vector>

namespace tbp::eval {

// `cost` is row-major [rows x cols] and must be finite. Returns min(rows, cols) pairs
// (row, col), no row or column used twice, with the least total cost; sorted by row, as
// scipy returns them. Ties between optimal assignments may resolve differently from scipy.
// Throws std::invalid_argument on a size mismatch or a non-finite cost.
std::vector<std::pair<int, int>> MinCostAssignment(const std::vector<double>& cost, int rows, int cols);

}  // namespace tbp::eval
