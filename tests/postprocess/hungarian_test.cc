// MinCostAssignment against brute force over every injective assignment on random small
// matrices (both orientations, with and without ties), plus hand cases and errors.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>

#include "eval/postprocess/hungarian.h"

namespace tbp::eval {
namespace {

// Least total cost over all ways to give each of the smaller side's items a distinct partner.
double BruteForceMin(const std::vector<double>& cost, int rows, int cols) {
  const bool by_row = rows <= cols;
  const int n = by_row ? rows : cols, m = by_row ? cols : rows;
  std::vector<char> used(m, 0);
  double best = std::numeric_limits<double>::infinity();
  std::function<void(int, double)> walk = [&](int i, double sum) {
    if (i == n) {
      best = std::min(best, sum);
      return;
    }
    for (int j = 0; j < m; ++j) {
      if (used[j]) continue;
      used[j] = 1;
      walk(i + 1, sum + (by_row ? cost[i * cols + j] : cost[j * cols + i]));
      used[j] = 0;
    }
  };
  walk(0, 0.0);
  return best;
}

void ExpectValidAndOptimal(const std::vector<double>& cost, int rows, int cols) {
  const auto pairs = MinCostAssignment(cost, rows, cols);
  ASSERT_EQ(pairs.size(), static_cast<size_t>(std::min(rows, cols))) << rows << "x" << cols;
  std::set<int> rs, cs;
  double total = 0.0;
  for (size_t k = 0; k < pairs.size(); ++k) {
    const auto [r, c] = pairs[k];
    ASSERT_TRUE(r >= 0 && r < rows && c >= 0 && c < cols);
    EXPECT_TRUE(rs.insert(r).second) << "row used twice";
    EXPECT_TRUE(cs.insert(c).second) << "column used twice";
    if (k > 0) EXPECT_LT(pairs[k - 1].first, r) << "pairs must be sorted by row";
    total += cost[r * cols + c];
  }
  EXPECT_NEAR(total, BruteForceMin(cost, rows, cols), 1e-9) << rows << "x" << cols;
}

TEST(Hungarian, MatchesBruteForceOnRandomMatrices) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> uniform(0.0, 10.0);
  for (int rows = 1; rows <= 7; ++rows) {
    for (int cols = 1; cols <= 7; ++cols) {
      if (std::min(rows, cols) > 5) continue;  // up to 5 x 7 and 7 x 5
      for (int trial = 0; trial < 20; ++trial) {
        std::vector<double> cost(rows * cols);
        for (double& c : cost) c = uniform(rng);
        ExpectValidAndOptimal(cost, rows, cols);
      }
    }
  }
}

TEST(Hungarian, MatchesBruteForceWithTiesAndNegativeCosts) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> small(-3, 3);
  for (int trial = 0; trial < 300; ++trial) {
    const int rows = 1 + trial % 5, cols = 1 + (trial / 5) % 7;
    std::vector<double> cost(rows * cols);
    for (double& c : cost) c = small(rng);
    ExpectValidAndOptimal(cost, rows, cols);
  }
}

TEST(Hungarian, HandCases) {
  // Greedy on row 0 (col 1, cost 1) would be fine here, but row 1 then needs col 0:
  // optimum 1 + 2 + 2 = 5 with (0,1), (1,0), (2,2).
  const std::vector<double> square = {4, 1, 3,  //
                                      2, 0, 5,  //
                                      3, 2, 2};
  EXPECT_EQ(MinCostAssignment(square, 3, 3), (std::vector<std::pair<int, int>>{{0, 1}, {1, 0}, {2, 2}}));
  // Wide: 2 rows, 3 columns; greedy row 0 -> col 0 (1) would force row 1 to 10.
  const std::vector<double> wide = {1, 2,  50,  //
                                    1, 10, 60};
  EXPECT_EQ(MinCostAssignment(wide, 2, 3), (std::vector<std::pair<int, int>>{{0, 1}, {1, 0}}));
  // Tall: the transpose of `wide`; pairs stay (row, col) and sorted by row.
  const std::vector<double> tall = {1,  1,   //
                                    2,  10,  //
                                    50, 60};
  EXPECT_EQ(MinCostAssignment(tall, 3, 2), (std::vector<std::pair<int, int>>{{0, 1}, {1, 0}}));
}

TEST(Hungarian, EmptyAndInvalid) {
  EXPECT_TRUE(MinCostAssignment({}, 0, 4).empty());
  EXPECT_TRUE(MinCostAssignment({}, 3, 0).empty());
  EXPECT_THROW(MinCostAssignment({1, 2, 3}, 2, 2), std::invalid_argument);
  EXPECT_THROW(MinCostAssignment({1, std::nan(""), 3, 4}, 2, 2), std::invalid_argument);
  EXPECT_THROW(MinCostAssignment({1, std::numeric_limits<double>::infinity()}, 1, 2), std::invalid_argument);
}

}  // namespace
}  // namespace tbp::eval
