// Small builders for the post-processing tests: grids from hand-written rows, masks from
// pixel lists, and a int32 map -> nested vector conversion for readable comparisons.
#pragma once

#include <ATen/ATen.h>

#include <utility>
#include <vector>

namespace tbp::eval::testing {

using Grid = std::vector<std::vector<int>>;
using Pixels = std::vector<std::pair<int, int>>;

// int32 [rows, cols] -> rows of ints.
inline Grid ToGrid(const at::Tensor& map) {
  const at::Tensor m = map.to(at::kInt).contiguous();
  Grid g(m.size(0), std::vector<int>(m.size(1)));
  for (int64_t r = 0; r < m.size(0); ++r) {
    for (int64_t c = 0; c < m.size(1); ++c) g[r][c] = m[r][c].item<int>();
  }
  return g;
}

inline at::Tensor FromGrid(const Grid& g) {
  at::Tensor t = at::zeros({static_cast<int64_t>(g.size()), static_cast<int64_t>(g[0].size())}, at::kInt);
  for (size_t r = 0; r < g.size(); ++r) {
    for (size_t c = 0; c < g[r].size(); ++c) t[r][c] = g[r][c];
  }
  return t;
}

// Probabilities [2, rows, cols]: (0.2, 0.8) on `fg`, (0.7, 0.3) elsewhere.
inline at::Tensor SegFromFg(int64_t rows, int64_t cols, const Pixels& fg) {
  at::Tensor seg = at::zeros({2, rows, cols}, at::kFloat);
  seg[0].fill_(0.7f);
  seg[1].fill_(0.3f);
  for (auto [r, c] : fg) {
    seg[0][r][c] = 0.2f;
    seg[1][r][c] = 0.8f;
  }
  return seg;
}

// Every pixel of the rectangle rows r0..r1, cols c0..c1 (inclusive).
inline Pixels Block(int r0, int r1, int c0, int c1) {
  Pixels p;
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) p.emplace_back(r, c);
  }
  return p;
}

inline Pixels AllPixels(int rows, int cols) { return Block(0, rows - 1, 0, cols - 1); }

// T = 2 on 4 x 6, HeadsNode-shaped ([T, C, X, Y]). t0: block rows 1..2 cols 0..1 with centre
// (1,1) (0.9; (2,0) = 0.5 is suppressed). t1: the block at cols 2..3 (centre (1,2), 0.8) and a
// new object at (0,5) (centre 0.7, raster-first, so raw id 1). Flow t0 = (0, +2): the block's
// warped centre (1.5, 2.5) matches t1's block at distance 0; (0,5) is 2.92 away but not
// assigned (one track, two candidates), so it takes the new id 2. Pixel (3,5) at t0 is a
// 0.5 / 0.5 tie: background.
struct HandCase {
  at::Tensor segmentation, centerness, offset, flow;
};

inline HandCase MakeHandCase() {
  const int64_t steps = 2, rows = 4, cols = 6;
  Pixels t1 = Block(1, 2, 2, 3);
  t1.emplace_back(0, 5);
  HandCase c;
  c.segmentation = at::stack({SegFromFg(rows, cols, Block(1, 2, 0, 1)), SegFromFg(rows, cols, t1)});
  c.segmentation[0][0][3][5] = 0.5f;
  c.segmentation[0][1][3][5] = 0.5f;
  c.centerness = at::zeros({steps, 1, rows, cols});
  c.centerness[0][0][1][1] = 0.9f;
  c.centerness[0][0][2][0] = 0.5f;
  c.centerness[1][0][1][2] = 0.8f;
  c.centerness[1][0][0][5] = 0.7f;
  c.offset = at::zeros({steps, 2, rows, cols});
  c.flow = at::zeros({steps, 2, rows, cols});
  c.flow[0][1].fill_(2.0f);
  return c;
}

// The expected consistent ids of MakeHandCase, frame t (by hand, see above).
inline Grid HandCaseInstance(int t) {
  if (t == 0) return {{0, 0, 0, 0, 0, 0}, {1, 1, 0, 0, 0, 0}, {1, 1, 0, 0, 0, 0}, {0, 0, 0, 0, 0, 0}};
  return {{0, 0, 0, 0, 0, 2}, {0, 0, 1, 1, 0, 0}, {0, 0, 1, 1, 0, 0}, {0, 0, 0, 0, 0, 0}};
}

}  // namespace tbp::eval::testing
