// Per-frame instance extraction (docs/evaluation.md): TC12 and TC12b, the strict centre
// threshold, the 100-centre cap (first in raster order), ties to the lowest centre, centres
// without foreground, the degenerate relabelling and the empty frame. Expected maps are by hand.
#include <gtest/gtest.h>

#include "eval/postprocess/instance_postprocess.h"
#include "tests/postprocess/postprocess_test_util.h"

namespace tbp::eval {
namespace {

using testing::AllPixels;
using testing::Grid;
using testing::SegFromFg;
using testing::ToGrid;

TEST(ExtractInstances, TC12) {
  at::Tensor heat = at::zeros({1, 5, 5});
  heat[0][1][1] = 0.9f;
  heat[0][1][2] = 0.5f;  // suppressed by (1,1) in its 3x3 window
  heat[0][3][4] = 0.6f;
  heat[0][4][0] = 0.1f;  // not > 0.1
  at::Tensor offset = at::zeros({2, 5, 5});
  offset[0][2][2] = 1.0f;  // (2,2) votes for (3,4)
  offset[1][2][2] = 2.0f;
  const at::Tensor seg = SegFromFg(5, 5, {{0, 0}, {0, 1}, {1, 1}, {2, 2}, {2, 3}, {3, 3}, {3, 4}, {4, 4}, {4, 0}});

  EXPECT_EQ(FindCentres(heat), (std::vector<Centre>{{1, 1}, {3, 4}}));
  const at::Tensor ids = ExtractInstances(seg, heat, offset);
  EXPECT_EQ(ids.scalar_type(), at::kInt);
  EXPECT_EQ(ToGrid(ids), (Grid{{1, 1, 0, 0, 0},  //
                               {0, 1, 0, 0, 0},
                               {0, 0, 2, 2, 0},
                               {0, 0, 0, 2, 2},
                               {1, 0, 0, 0, 2}}));
  // Centerness without its channel axis reads the same.
  EXPECT_TRUE(ExtractInstances(seg, heat[0], offset).equal(ids));
}

TEST(ExtractInstances, TC12bPlateauBothSurvive) {
  at::Tensor heat = at::zeros({3, 4});
  heat[1][1] = 0.7f;
  heat[1][2] = 0.7f;
  EXPECT_EQ(FindCentres(heat), (std::vector<Centre>{{1, 1}, {1, 2}}));
  // Foreground everywhere but (0,0), no offset: columns 0..1 are nearer (1,1), 2..3 nearer (1,2).
  testing::Pixels fg = AllPixels(3, 4);
  fg.erase(fg.begin());
  const at::Tensor ids = ExtractInstances(SegFromFg(3, 4, fg), heat, at::zeros({2, 3, 4}));
  EXPECT_EQ(ToGrid(ids), (Grid{{0, 1, 2, 2}, {1, 1, 2, 2}, {1, 1, 2, 2}}));
}

TEST(ExtractInstances, NoBackgroundMakesTheSmallestIdZero) {
  // FIERY's relabelling maps the sorted unique values {1, 2} to {0, 1}: with every pixel
  // foreground, the first instance becomes background.
  at::Tensor heat = at::zeros({1, 4});
  heat[0][0] = 0.5f;
  heat[0][3] = 0.6f;
  const at::Tensor ids = ExtractInstances(SegFromFg(1, 4, AllPixels(1, 4)), heat, at::zeros({2, 1, 4}));
  EXPECT_EQ(ToGrid(ids), (Grid{{0, 0, 1, 1}}));
}

TEST(ExtractInstances, ThresholdIsStrictInFloat32) {
  at::Tensor heat = at::zeros({3, 7});
  heat[1][0] = 0.1f;                       // exactly the threshold (as float32): dropped
  heat[1][3] = std::nextafter(0.1f, 1.f);  // the next float32 up: kept
  heat[1][6] = 0.05f;
  EXPECT_EQ(FindCentres(heat), (std::vector<Centre>{{1, 3}}));
  // The same value held in double is still the float32 0.1 and still dropped.
  EXPECT_EQ(FindCentres(heat.to(at::kDouble)), (std::vector<Centre>{{1, 3}}));
  PostprocessParams higher;
  higher.centre_threshold = 0.5;
  EXPECT_TRUE(FindCentres(heat, higher).empty());
}

TEST(ExtractInstances, NmsWindowAndBorders) {
  // 3 x 3: corners can be centres (padding never wins); (0,2) is two columns from (0,0),
  // outside its window, but a diagonal neighbour of the stronger (1,3), so it goes.
  at::Tensor heat = at::zeros({4, 5});
  heat[0][0] = 0.5f;
  heat[0][2] = 0.3f;
  heat[1][3] = 0.4f;
  heat[3][4] = 0.2f;
  EXPECT_EQ(FindCentres(heat), (std::vector<Centre>{{0, 0}, {1, 3}, {3, 4}}));
  PostprocessParams wide;
  wide.nms_kernel = 5;  // (3,4) is now within 2 of the stronger (1,3)
  EXPECT_EQ(FindCentres(heat, wide), (std::vector<Centre>{{0, 0}, {1, 3}}));
}

TEST(ExtractInstances, KeepsFirstHundredCentresInRasterOrderNotTheHighest) {
  // 150 isolated peaks on the even cells of a 20 x 30 grid, rising in raster order, so the
  // 50 strongest are exactly the ones dropped.
  const int rows = 20, cols = 30;
  at::Tensor heat = at::zeros({1, rows, cols});
  std::vector<Centre> all;
  for (int r = 0; r < rows; r += 2) {
    for (int c = 0; c < cols; c += 2) {
      heat[0][r][c] = 0.2f + 0.005f * static_cast<float>(all.size());
      all.emplace_back(r, c);
    }
  }
  ASSERT_EQ(all.size(), 150u);
  const std::vector<Centre> expected(all.begin(), all.begin() + 100);  // rows 0..10 and (12, 0..18)
  EXPECT_EQ(FindCentres(heat), expected);
  EXPECT_EQ(expected.back(), Centre(12, 18));

  // Foreground everywhere but one corner, so the relabelling keeps ids 1..100.
  testing::Pixels fg = AllPixels(rows, cols);
  fg.pop_back();  // (19, 29)
  const at::Tensor ids = ExtractInstances(SegFromFg(rows, cols, fg), heat, at::zeros({2, rows, cols}));
  EXPECT_EQ(ids.max().item<int>(), 100);
  // (18, 28), a dropped (and strong) peak, goes to the nearest kept centre (10, 28):
  // list index 5 * 15 + 14 = 89, id 90.
  EXPECT_EQ(ids[18][28].item<int>(), 90);
  EXPECT_EQ(ids[0][0].item<int>(), 1);
  EXPECT_EQ(ids[12][18].item<int>(), 100);
  EXPECT_EQ(ids[19][29].item<int>(), 0);

  PostprocessParams few;
  few.max_centres = 3;
  EXPECT_EQ(FindCentres(heat, few), (std::vector<Centre>{{0, 0}, {0, 2}, {0, 4}}));
}

TEST(ExtractInstances, TiesGoToTheLowestCentre) {
  // Centres (0,2) and (2,0) (raster order); pixel (2,2) is 2 from both -> id 1, the first.
  at::Tensor heat = at::zeros({5, 5});
  heat[0][2] = 0.9f;
  heat[2][0] = 0.8f;
  const at::Tensor seg = SegFromFg(5, 5, {{0, 2}, {2, 0}, {2, 2}});
  EXPECT_EQ(ToGrid(ExtractInstances(seg, heat, at::zeros({2, 5, 5}))),
            (Grid{{0, 0, 1, 0, 0}, {0, 0, 0, 0, 0}, {2, 0, 1, 0, 0}, {0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}}));
  // Through an offset: (4,4) votes for (1,1), equidistant from both (sqrt 2) -> id 1.
  at::Tensor offset = at::zeros({2, 5, 5});
  offset[0][4][4] = -3.0f;
  offset[1][4][4] = -3.0f;
  const at::Tensor seg2 = SegFromFg(5, 5, {{0, 2}, {2, 0}, {4, 4}});
  EXPECT_EQ(ExtractInstances(seg2, heat, offset)[4][4].item<int>(), 1);
}

TEST(ExtractInstances, CentresIgnoreForegroundAndUnusedCentresVanish) {
  // 1 x 7: centres at cols 0, 3, 6, all on background pixels. Foreground at cols 1 and 5:
  // raw ids 1 (nearest col 0) and 3 (nearest col 6); centre 2 has no voter and vanishes.
  at::Tensor heat = at::zeros({1, 7});
  heat[0][0] = 0.5f;
  heat[0][3] = 0.6f;
  heat[0][6] = 0.7f;
  const at::Tensor ids = ExtractInstances(SegFromFg(1, 7, {{0, 1}, {0, 5}}), heat, at::zeros({2, 1, 7}));
  EXPECT_EQ(ToGrid(ids), (Grid{{0, 1, 0, 0, 0, 2, 0}}));
}

TEST(ExtractInstances, ArgmaxTieIsBackgroundAndLogitsWork) {
  at::Tensor heat = at::zeros({1, 3});
  heat[0][1] = 0.9f;
  // Logits (not probabilities): col 0 foreground, col 1 a tie (background), col 2 background.
  at::Tensor seg = at::zeros({2, 1, 3});
  seg[0][0][0] = -2.0f;
  seg[1][0][0] = 3.0f;
  seg[0][0][1] = 1.5f;
  seg[1][0][1] = 1.5f;
  seg[0][0][2] = 4.0f;
  seg[1][0][2] = -1.0f;
  EXPECT_EQ(ToGrid(ExtractInstances(seg, heat, at::zeros({2, 1, 3}))), (Grid{{1, 0, 0}}));
}

TEST(ExtractInstances, NoCentreMeansAllBackground) {
  const at::Tensor heat = at::full({1, 4, 4}, 0.1f);  // nothing > 0.1
  const at::Tensor ids = ExtractInstances(SegFromFg(4, 4, AllPixels(4, 4)), heat, at::zeros({2, 4, 4}));
  EXPECT_EQ(ids.sizes(), at::IntArrayRef({4, 4}));
  EXPECT_EQ(ids.scalar_type(), at::kInt);
  EXPECT_EQ(ids.count_nonzero().item<int64_t>(), 0);
}

TEST(ExtractInstances, RejectsBadShapes) {
  EXPECT_THROW(ExtractInstances(at::zeros({3, 4, 4}), at::zeros({1, 4, 4}), at::zeros({2, 4, 4})), c10::Error);
  EXPECT_THROW(ExtractInstances(at::zeros({2, 4, 4}), at::zeros({1, 4, 5}), at::zeros({2, 4, 4})), c10::Error);
  EXPECT_THROW(ExtractInstances(at::zeros({2, 4, 4}), at::zeros({1, 4, 4}), at::zeros({1, 4, 4})), c10::Error);
  PostprocessParams even;
  even.nms_kernel = 2;
  EXPECT_THROW(FindCentres(at::zeros({4, 4}), even), c10::Error);
}

}  // namespace
}  // namespace tbp::eval
