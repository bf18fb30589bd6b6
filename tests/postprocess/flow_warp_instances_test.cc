// Flow-warped future instances (eval/postprocess/flow_warp_instances.h) on hand-worked cases:
// a car moving one row per frame and a parked one, fractional flow accumulating with the
// displacement rounded once per instance, a non-finite flow, the mean over an instance's cells
// read where it is, leaving the grid for good, two instances meeting, and the whole Postprocess
// with FutureInstances::kFlowWarp.
#include <gtest/gtest.h>

#include <limits>

#include "eval/postprocess/flow_warp_instances.h"
#include "eval/postprocess/instance_postprocess.h"
#include "tests/postprocess/postprocess_test_util.h"

namespace tbp::eval {
namespace {

using testing::Block;
using testing::Grid;
using testing::Pixels;
using testing::SegFromFg;
using testing::ToGrid;

at::Tensor Ids(int64_t rows, int64_t cols, const std::vector<std::pair<int, Pixels>>& instances) {
  at::Tensor ids = at::zeros({rows, cols}, at::kInt);
  for (const auto& [id, pixels] : instances) {
    for (auto [r, c] : pixels) ids[r][c] = id;
  }
  return ids;
}

// Flow [T, 2, rows, cols] equal to (dr, dc) on `pixels` of every frame, 0 elsewhere.
at::Tensor FlowOn(int64_t steps, int64_t rows, int64_t cols, const Pixels& pixels, float dr, float dc) {
  at::Tensor flow = at::zeros({steps, 2, rows, cols});
  for (int64_t t = 0; t < steps; ++t) {
    for (auto [r, c] : pixels) {
      flow[t][0][r][c] = dr;
      flow[t][1][r][c] = dc;
    }
  }
  return flow;
}

TEST(FlowWarpInstancesTest, MovingCarAdvancesAndParkedCarStays) {
  // Car 1: rows 0..1, cols 0..1, flow (+1, 0) wherever it can be (cols 0..1, every row).
  // Car 2: the single cell (6, 5), flow 0.
  const at::Tensor present = Ids(8, 6, {{1, Block(0, 1, 0, 1)}, {2, {{6, 5}}}});
  const at::Tensor flow = FlowOn(4, 8, 6, Block(0, 7, 0, 1), 1.0f, 0.0f);
  const at::Tensor out = WarpInstancesByFlow(present, flow);
  ASSERT_EQ(out.sizes(), at::IntArrayRef({4, 8, 6}));
  EXPECT_EQ(out.scalar_type(), at::kInt);
  EXPECT_EQ(ToGrid(out[0]), ToGrid(present));
  for (int t = 1; t < 4; ++t) {
    EXPECT_EQ(ToGrid(out[t]), ToGrid(Ids(8, 6, {{1, Block(t, t + 1, 0, 1)}, {2, {{6, 5}}}}))) << "frame " << t;
  }
}

TEST(FlowWarpInstancesTest, FractionalFlowAccumulatesAndTheShapeMovesWhole) {
  // A 1x2 car at cols 1..2 and 0.5 cells per frame: the displacements 0.5, 1.0, 1.5, 2.0 round
  // (half to even) to 0, 1, 2, 2, once for both cells, so the car keeps its two cells. Rounding
  // each cell's position instead would fold 1.5 and 2.5 onto col 2 in frame 1.
  const at::Tensor present = Ids(1, 8, {{1, Block(0, 0, 1, 2)}});
  const at::Tensor flow = FlowOn(5, 1, 8, Block(0, 0, 0, 7), 0.0f, 0.5f);
  const at::Tensor out = WarpInstancesByFlow(present, flow);
  const std::vector<int> first_col = {1, 1, 2, 3, 3};
  for (int t = 0; t < 5; ++t) {
    EXPECT_EQ(ToGrid(out[t]), ToGrid(Ids(1, 8, {{1, Block(0, 0, first_col[t], first_col[t] + 1)}}))) << "frame " << t;
  }
}

TEST(FlowWarpInstancesTest, NonFiniteFlowEndsTheInstance) {
  at::Tensor flow = at::zeros({3, 2, 1, 4});
  flow[0][0][0][1] = std::numeric_limits<float>::quiet_NaN();
  const at::Tensor out = WarpInstancesByFlow(Ids(1, 4, {{1, {{0, 1}}}, {2, {{0, 3}}}}), flow);
  EXPECT_EQ(ToGrid(out[1]), (Grid{{0, 0, 0, 2}}));
  EXPECT_EQ(ToGrid(out[2]), (Grid{{0, 0, 0, 2}}));
}

TEST(FlowWarpInstancesTest, MeanFlowOverTheCellsWhereTheInstanceIs) {
  // A 1x2 car at cols 0..1. Frame 0's flow on its cells is (0, 1) and (0, 3): mean 2, so in
  // frame 1 it covers cols 2..3. Frame 1's flow there is (0, 4) on col 2 and 0 on col 3:
  // mean 2 again (not frame 1's flow at its PRESENT cells, which is 0), so frame 2: cols 4..5.
  at::Tensor flow = at::zeros({3, 2, 1, 8});
  flow[0][1][0][0] = 1.0f;
  flow[0][1][0][1] = 3.0f;
  flow[1][1][0][2] = 4.0f;
  const at::Tensor out = WarpInstancesByFlow(Ids(1, 8, {{1, Block(0, 0, 0, 1)}}), flow);
  EXPECT_EQ(ToGrid(out[1]), (Grid{{0, 0, 1, 1, 0, 0, 0, 0}}));
  EXPECT_EQ(ToGrid(out[2]), (Grid{{0, 0, 0, 0, 1, 1, 0, 0}}));
}

TEST(FlowWarpInstancesTest, CellsOutsideTheGridAreDroppedAndALeftInstanceStaysGone) {
  // A 1x2 car at cols 4..5 of 6 moving +1 col per frame: frame 1 keeps col 5 only, frame 2
  // nothing. Frame 2's flow of -5 at every cell would bring it back; it stays gone.
  at::Tensor flow = FlowOn(4, 1, 6, Block(0, 0, 0, 5), 0.0f, 1.0f);
  flow[2].fill_(0.0f);
  flow[2][1].fill_(-5.0f);
  const at::Tensor out = WarpInstancesByFlow(Ids(1, 6, {{3, Block(0, 0, 4, 5)}}), flow);
  EXPECT_EQ(ToGrid(out[1]), (Grid{{0, 0, 0, 0, 0, 3}}));
  EXPECT_EQ(ToGrid(out[2]), (Grid{{0, 0, 0, 0, 0, 0}}));
  EXPECT_EQ(ToGrid(out[3]), (Grid{{0, 0, 0, 0, 0, 0}}));
}

TEST(FlowWarpInstancesTest, WhereInstancesMeetTheSmallerIdKeepsTheCell) {
  // Id 2 at col 0 moves +1, id 1 at col 2 moves -1: both land on col 1 in frame 1.
  at::Tensor flow = at::zeros({2, 2, 1, 3});
  flow[0][1][0][0] = 1.0f;
  flow[0][1][0][2] = -1.0f;
  const at::Tensor out = WarpInstancesByFlow(Ids(1, 3, {{2, {{0, 0}}}, {1, {{0, 2}}}}), flow);
  EXPECT_EQ(ToGrid(out[1]), (Grid{{0, 1, 0}}));
}

TEST(FlowWarpInstancesTest, BadShapesAreNamed) {
  const at::Tensor present = at::zeros({4, 5}, at::kInt);
  EXPECT_THROW(
      {
        try {
          WarpInstancesByFlow(present, at::zeros({3, 2, 4, 6}));
        } catch (const c10::Error& e) {
          EXPECT_NE(std::string(e.what()).find("flow must be floating [T, 2, 4, 5]"), std::string::npos) << e.what();
          throw;
        }
      },
      c10::Error);
  EXPECT_THROW(WarpInstancesByFlow(at::zeros({4, 5}), at::zeros({3, 2, 4, 5})), c10::Error);  // float ids
}

TEST(FlowWarpInstancesTest, PostprocessDecodesThePresentAndMovesItsInstances) {
  // Present: a 2x2 vehicle at rows 1..2, cols 0..1 with its centre (1, 1); the future heads
  // see nothing at all, and the flow says +1 col per frame on every cell. FIERY's decoding
  // loses the vehicle in the future; the flow-warped decoding moves its instance, and leaves
  // the segmentation the head's (empty in the future).
  const int64_t steps = 3, rows = 4, cols = 6;
  const at::Tensor empty = SegFromFg(rows, cols, {});
  const at::Tensor segmentation = at::stack({SegFromFg(rows, cols, Block(1, 2, 0, 1)), empty, empty});
  at::Tensor centerness = at::zeros({steps, 1, rows, cols});
  centerness[0][0][1][1] = 0.9f;
  const at::Tensor offset = at::zeros({steps, 2, rows, cols});
  const at::Tensor flow = FlowOn(steps, rows, cols, Block(0, rows - 1, 0, cols - 1), 0.0f, 1.0f);

  const PostprocessResult fiery = Postprocess(segmentation, centerness, offset, flow);
  EXPECT_EQ(fiery.instance[1].sum().item<int>(), 0);
  PostprocessParams params;
  params.future = PostprocessParams::FutureInstances::kFlowWarp;
  const PostprocessResult warped = Postprocess(segmentation, centerness, offset, flow, params);
  EXPECT_EQ(ToGrid(warped.instance[0]), ToGrid(fiery.instance[0]));
  for (int t = 0; t < steps; ++t) {
    EXPECT_EQ(ToGrid(warped.segmentation[t]), ToGrid(fiery.segmentation[t])) << "frame " << t;
  }
  EXPECT_EQ(warped.segmentation[1].sum().item<int>(), 0);
  for (int t = 1; t < steps; ++t) {
    const Grid want = ToGrid(Ids(rows, cols, {{1, Block(1, 2, t, t + 1)}}));
    EXPECT_EQ(ToGrid(warped.instance[t]), want) << "frame " << t;
  }
  EXPECT_EQ(warped.segmentation.scalar_type(), at::kByte);
}

}  // namespace
}  // namespace tbp::eval
