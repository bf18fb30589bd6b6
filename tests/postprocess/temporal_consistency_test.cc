// Temporal consistency (docs/evaluation.md): TC13 with its distance of exactly 3.0, matching
// one frame back only, FIERY's quirks (empty frames copy raw ids and leave `largest` alone; the
// first unique id is taken for background) and the whole Postprocess on a hand case.
#include <gtest/gtest.h>

#include "eval/postprocess/instance_postprocess.h"
#include "tests/postprocess/postprocess_test_util.h"

namespace tbp::eval {
namespace {

using testing::Block;
using testing::Grid;
using testing::Pixels;
using testing::SegFromFg;
using testing::ToGrid;

// int32 [T, rows, cols] from per-frame lists of (id, pixels).
at::Tensor RawIds(int64_t steps, int64_t rows, int64_t cols,
                  const std::vector<std::vector<std::pair<int, Pixels>>>& frames) {
  at::Tensor raw = at::zeros({steps, rows, cols}, at::kInt);
  for (size_t t = 0; t < frames.size(); ++t) {
    for (const auto& [id, pixels] : frames[t]) {
      for (auto [r, c] : pixels) raw[t][r][c] = id;
    }
  }
  return raw;
}

// The single row of each frame of a [T, 1, cols] map.
std::vector<std::vector<int>> Rows(const at::Tensor& map) {
  std::vector<std::vector<int>> out;
  for (int64_t t = 0; t < map.size(0); ++t) out.push_back(ToGrid(map[t])[0]);
  return out;
}

at::Tensor RawRows(const std::vector<std::vector<int>>& rows) {
  at::Tensor raw = at::zeros({static_cast<int64_t>(rows.size()), 1, static_cast<int64_t>(rows[0].size())}, at::kInt);
  for (size_t t = 0; t < rows.size(); ++t) {
    for (size_t c = 0; c < rows[t].size(); ++c) raw[t][0][c] = rows[t][c];
  }
  return raw;
}

TEST(TemporalConsistency, TC13) {
  const at::Tensor raw = RawIds(4, 6, 10,
                                {{{1, Block(1, 2, 1, 2)}, {2, Block(1, 2, 6, 7)}},
                                 {{1, Block(1, 2, 7, 8)}, {2, Block(1, 2, 2, 3)}, {3, Block(4, 5, 4, 5)}},
                                 {{1, Block(4, 5, 5, 6)}, {2, Block(1, 2, 3, 4)}},
                                 {{1, Block(1, 2, 7, 8)}}});
  at::Tensor flow = at::zeros({4, 2, 6, 10});
  flow.select(1, 1).fill_(1.0f);  // (0, +1) px everywhere
  // Expected, by hand: t1 cols 2..3 -> 1, cols 7..8 -> 2, new -> 3; t2 rows 4..5 -> 3,
  // rows 1..2 -> 1; t3: paired with id 1 (warped (1.5, 4.5)) at exactly 3.0, rejected -> 4.
  const at::Tensor expected = RawIds(4, 6, 10,
                                     {{{1, Block(1, 2, 1, 2)}, {2, Block(1, 2, 6, 7)}},
                                      {{2, Block(1, 2, 7, 8)}, {1, Block(1, 2, 2, 3)}, {3, Block(4, 5, 4, 5)}},
                                      {{3, Block(4, 5, 5, 6)}, {1, Block(1, 2, 3, 4)}},
                                      {{4, Block(1, 2, 7, 8)}}});
  const at::Tensor cons = MakeTemporallyConsistent(raw, flow);
  EXPECT_EQ(cons.scalar_type(), at::kInt);
  for (int64_t t = 0; t < 4; ++t) EXPECT_EQ(ToGrid(cons[t]), ToGrid(expected[t])) << "t = " << t;

  // A threshold just above 3 accepts the t3 pair: id 1 continues.
  const at::Tensor loose = MakeTemporallyConsistent(raw, flow, 3.01);
  EXPECT_EQ(loose[3][1][7].item<int>(), 1);
  // Without the flow, t1's instances are 1 px further than with it but still matched.
  const at::Tensor still = MakeTemporallyConsistent(raw, at::zeros({4, 2, 6, 10}));
  EXPECT_EQ(still[1][1][2].item<int>(), 1);
  EXPECT_EQ(still[1][1][7].item<int>(), 2);
}

TEST(TemporalConsistency, MatchesOnlyOneFrameBack) {
  // A (cols 0..1) is missing at t1 and back at t2: it is matched against t1 only, so new id 3.
  const at::Tensor raw = RawRows({{1, 1, 0, 0, 0, 0, 0, 2, 2, 0},  //
                                  {0, 0, 0, 0, 0, 0, 0, 1, 1, 0},
                                  {1, 1, 0, 0, 0, 0, 0, 2, 2, 0}});
  const at::Tensor cons = MakeTemporallyConsistent(raw, at::zeros({3, 2, 1, 10}));
  EXPECT_EQ(Rows(cons),
            (std::vector<std::vector<int>>{
                {1, 1, 0, 0, 0, 0, 0, 2, 2, 0}, {0, 0, 0, 0, 0, 0, 0, 2, 2, 0}, {3, 3, 0, 0, 0, 0, 0, 2, 2, 0}}));
}

TEST(TemporalConsistency, EmptyFrameQuirkReproducesFiery) {
  // FIERY's behaviour, kept: t1 is empty, so t2 is copied verbatim (raw ids 1, 2: id 1 now
  // names a different object than at t0) and `largest` stays 1. At t3 the object at cols 8..9
  // keeps id 2, and the unmatched one (4 px from the nearest track) gets ++largest = 2 as well:
  // two instances share an id within one frame.
  const at::Tensor raw = RawRows({{1, 1, 0, 0, 0, 0, 0, 0, 0, 0},  //
                                  {0, 0, 0, 0, 0, 0, 0, 0, 0, 0},
                                  {0, 0, 0, 0, 1, 1, 0, 0, 2, 2},
                                  {2, 2, 0, 0, 0, 0, 0, 0, 1, 1}});
  const at::Tensor cons = MakeTemporallyConsistent(raw, at::zeros({4, 2, 1, 10}));
  EXPECT_EQ(Rows(cons), (std::vector<std::vector<int>>{{1, 1, 0, 0, 0, 0, 0, 0, 0, 0},
                                                       {0, 0, 0, 0, 0, 0, 0, 0, 0, 0},
                                                       {0, 0, 0, 0, 1, 1, 0, 0, 2, 2},
                                                       {2, 2, 0, 0, 0, 0, 0, 0, 2, 2}}));
  // An empty present frame: largest = 0, t1 is copied, and t2's new object takes id 1 again.
  const at::Tensor raw2 = RawRows({{0, 0, 0, 0, 0, 0},  //
                                   {1, 1, 0, 0, 0, 0},
                                   {1, 1, 0, 0, 2, 2}});
  EXPECT_EQ(Rows(MakeTemporallyConsistent(raw2, at::zeros({3, 2, 1, 6}))),
            (std::vector<std::vector<int>>{{0, 0, 0, 0, 0, 0}, {1, 1, 0, 0, 0, 0}, {1, 1, 0, 0, 1, 1}}));
}

TEST(TemporalConsistency, FirstUniqueIdIsTakenForBackground) {
  // No background at t0: its sorted unique ids are {1, 2} and FIERY drops the first, so
  // only id 2 is tracked; the left object gets a new id at t1 although it did not move.
  const at::Tensor raw = RawRows({{1, 1, 1, 1, 1, 2, 2, 2, 2, 2},  //
                                  {1, 1, 1, 1, 1, 2, 2, 2, 2, 2}});
  EXPECT_EQ(Rows(MakeTemporallyConsistent(raw, at::zeros({2, 2, 1, 10}))),
            (std::vector<std::vector<int>>{{1, 1, 1, 1, 1, 2, 2, 2, 2, 2}, {3, 3, 3, 3, 3, 2, 2, 2, 2, 2}}));
}

TEST(TemporalConsistency, UsesUnroundedMeansAndTheGlobalAssignment) {
  // Track 1 at cols 0..1 (mean 0.5), track 2 at cols 2..4 (mean 3) on a 1 x 12 row.
  // t1: raw 1 = cols 5..6 (mean 5.5), raw 2 = cols 2..3 (mean 2.5). Greedy nearest would give
  // track 2 raw 2 (0.5) and leave track 1 5.0 from raw 1 (rejected); the optimal assignment
  // is 1 -> raw 2 (2.0) and 2 -> raw 1 (2.5), total 4.5 < 5.5. The 2.5 also needs the
  // un-rounded mean: rounding 5.5 half-to-even to 6 would make it exactly 3, rejected.
  const at::Tensor raw = RawRows({{1, 1, 2, 2, 2, 0, 0, 0, 0, 0, 0, 0},  //
                                  {0, 0, 2, 2, 0, 1, 1, 0, 0, 0, 0, 0}});
  EXPECT_EQ(Rows(MakeTemporallyConsistent(raw, at::zeros({2, 2, 1, 12})))[1],
            (std::vector<int>{0, 0, 1, 1, 0, 2, 2, 0, 0, 0, 0, 0}));
}

TEST(TemporalConsistency, RejectsBadShapes) {
  EXPECT_THROW(MakeTemporallyConsistent(at::zeros({2, 3, 3}), at::zeros({2, 2, 3, 3})), c10::Error);  // float ids
  EXPECT_THROW(MakeTemporallyConsistent(at::zeros({2, 3, 3}, at::kInt), at::zeros({2, 2, 3, 4})), c10::Error);
}

TEST(Postprocess, HandCase) {
  const testing::HandCase c = testing::MakeHandCase();
  const int64_t steps = 2, rows = 4, cols = 6;
  const at::Tensor &seg = c.segmentation, &heat = c.centerness, &offset = c.offset, &flow = c.flow;
  const PostprocessResult result = Postprocess(seg, heat, offset, flow);
  ASSERT_EQ(result.instance.sizes(), at::IntArrayRef({steps, rows, cols}));
  EXPECT_EQ(result.instance.scalar_type(), at::kInt);
  EXPECT_EQ(ToGrid(result.instance[0]), testing::HandCaseInstance(0));
  EXPECT_EQ(ToGrid(result.instance[1]), testing::HandCaseInstance(1));
  ASSERT_EQ(result.segmentation.sizes(), at::IntArrayRef({steps, rows, cols}));
  EXPECT_EQ(result.segmentation.scalar_type(), at::kByte);
  EXPECT_EQ(ToGrid(result.segmentation[0]), (Grid{{0, 0, 0, 0, 0, 0},  //
                                                  {1, 1, 0, 0, 0, 0},
                                                  {1, 1, 0, 0, 0, 0},
                                                  {0, 0, 0, 0, 0, 0}}));
  EXPECT_EQ(ToGrid(result.segmentation[1]), (Grid{{0, 0, 0, 0, 0, 1},  //
                                                  {0, 0, 1, 1, 0, 0},
                                                  {0, 0, 1, 1, 0, 0},
                                                  {0, 0, 0, 0, 0, 0}}));
  // Wrong shapes are refused.
  EXPECT_THROW(Postprocess(seg, heat, offset, flow.slice(0, 0, 1)), c10::Error);
}

TEST(Postprocess, SegmentationArgmaxTakesTheFirstMaximum) {
  at::Tensor seg = at::zeros({1, 3, 1, 3});
  seg[0][2][0][0] = 1.0f;  // class 2
  seg[0][1][0][1] = 1.0f;  // classes 1 and 2 tie -> 1
  seg[0][2][0][1] = 1.0f;
  EXPECT_EQ(ToGrid(SegmentationArgmax(seg)[0]), (Grid{{2, 1, 0}}));
}

}  // namespace
}  // namespace tbp::eval
