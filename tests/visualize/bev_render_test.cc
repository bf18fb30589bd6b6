// RenderBev, checked on the PNG it becomes: every picture is written with cv::imwrite and
// read back with cv::imread before its pixels are compared with hand-worked colours.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <set>

#include <unistd.h>

#include "eval/visualize/bev_render.h"

namespace tbp::visualize {
namespace {
namespace fs = std::filesystem;

// Grid of the tests: X = 40 rows (forward), Y = 30 columns (left), 3 pixels per cell, 0.5 m.
constexpr int kT = 5, kX = 40, kY = 30, kCp = 3;

cv::Mat RoundTrip(const cv::Mat& picture, const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("tbp_visualize_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / (name + ".png")).string();
  EXPECT_TRUE(cv::imwrite(path, picture));
  cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  fs::remove_all(dir);
  return back;
}

// The colour at the centre of picture cell (row, col).
cv::Vec3b CellColour(const cv::Mat& m, int row, int col) { return m.at<cv::Vec3b>(row * kCp + 1, col * kCp + 1); }

// Hand blend toward white, as documented: round(c * (1 - a) + 255 * a).
cv::Vec3b Faded(cv::Vec3b c, double a) {
  cv::Vec3b out;
  for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>(std::lround(c[k] * (1 - a) + 255 * a));
  return out;
}

int Brightness(cv::Vec3b c) { return c[0] + c[1] + c[2]; }

BevRenderOptions Options() {
  BevRenderOptions o;
  o.cell_pixels = kCp;
  o.resolution_m = 0.5;
  return o;
}

TEST(BevRender, PngRoundTripHasTheExpectedColours) {
  at::Tensor instance = at::zeros({kT, kX, kY}, at::kInt);
  // Id 7 in the present at grid cells (35,25), (35,24) (ahead, to the left) and in the
  // last future frame at (30,25); id 3 only in frame 4, at (5,2) (behind, right), on the
  // drivable area; id 9 in frame 4 under id 7's present cell (35,24).
  instance[0][35][25] = 7;
  instance[0][35][24] = 7;
  instance[4][30][25] = 7;
  instance[2][30][20] = 7;
  instance[4][5][2] = 3;
  instance[4][35][24] = 9;
  at::Tensor hdmap = at::zeros({2, kX, kY}, at::kByte);
  hdmap[0].slice(0, 0, 10).fill_(1);  // drivable: the 10 rearmost rows
  hdmap[1][2].fill_(1);               // a lane along grid row 2

  const cv::Mat picture = RenderBev(instance, hdmap, at::Tensor(), Options());
  const cv::Mat m = RoundTrip(picture, "bev");
  ASSERT_FALSE(m.empty());
  ASSERT_EQ(m.rows, kX * kCp);
  ASSERT_EQ(m.cols, kY * kCp);

  // Grid cell (i, j) is picture cell (X-1-i, Y-1-j): forward up, left on the left.
  const cv::Vec3b c7 = InstanceColour(7);
  EXPECT_EQ(CellColour(m, 4, 4), c7);                // (35,25), present: full colour
  EXPECT_EQ(CellColour(m, 4, 5), c7);                // (35,24): present on top of id 9
  EXPECT_EQ(CellColour(m, 9, 4), Faded(c7, 0.65));   // (30,25), t = 4: 0.65 * 4 / 4
  EXPECT_EQ(CellColour(m, 9, 9), Faded(c7, 0.325));  // (30,20), t = 2: 0.65 * 2 / 4
  EXPECT_LT(Brightness(CellColour(m, 4, 4)), Brightness(CellColour(m, 9, 9)));
  EXPECT_LT(Brightness(CellColour(m, 9, 9)), Brightness(CellColour(m, 9, 4)));
  EXPECT_EQ(CellColour(m, 34, 27), Faded(InstanceColour(3), 0.65));  // (5,2), over the map
  // Every pixel of a cell has the cell's colour.
  for (int r = 4 * kCp; r < 5 * kCp; ++r) {
    for (int c = 4 * kCp; c < 5 * kCp; ++c) EXPECT_EQ(m.at<cv::Vec3b>(r, c), c7);
  }

  EXPECT_EQ(CellColour(m, 19, 1), kBackground);  // (20,28): nothing there
  EXPECT_EQ(CellColour(m, 31, 14), kDrivable);   // (8,15): drivable, no instance
  EXPECT_EQ(CellColour(m, 37, 14), kLane);       // (2,15): lane on drivable, fully lane
  EXPECT_EQ(CellColour(m, 39, 0), kDrivable);    // (0,29): the rear left corner

  // Ego: 4.084 x 1.73 m at 6 px/m around the picture centre (45, 60): columns
  // lround(45 -+ 5.19) = 40..49, rows lround(60 -+ 12.252) = 48..71, front quarter rows
  // 48..53 (lround(48 + 0.25 * 24) = 54 is the first body row).
  EXPECT_EQ(m.at<cv::Vec3b>(49, 45), kEgoFront);
  EXPECT_EQ(m.at<cv::Vec3b>(53, 40), kEgoFront);
  EXPECT_EQ(m.at<cv::Vec3b>(54, 49), kEgoBody);
  EXPECT_EQ(m.at<cv::Vec3b>(71, 45), kEgoBody);
  EXPECT_EQ(m.at<cv::Vec3b>(47, 45), kBackground);
  EXPECT_EQ(m.at<cv::Vec3b>(72, 45), kBackground);
  EXPECT_EQ(m.at<cv::Vec3b>(60, 39), kBackground);
  EXPECT_EQ(m.at<cv::Vec3b>(60, 50), kBackground);
}

TEST(BevRender, ForwardIsUpAndLeftIsLeft) {
  at::Tensor instance = at::zeros({1, kX, kY}, at::kInt);
  instance[0][kX - 1][kY - 1] = 1;  // front-left corner of the grid (x_max, y_max)
  instance[0][kX - 1][0] = 2;       // front-right
  instance[0][0][kY - 1] = 3;       // rear-left
  BevRenderOptions o = Options();
  o.draw_ego = false;
  const cv::Mat m = RoundTrip(RenderBev(instance, at::Tensor(), at::Tensor(), o), "orientation");
  ASSERT_EQ(m.size(), cv::Size(kY * kCp, kX * kCp));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0), InstanceColour(1));              // top left
  EXPECT_EQ(m.at<cv::Vec3b>(0, m.cols - 1), InstanceColour(2));     // top right
  EXPECT_EQ(m.at<cv::Vec3b>(m.rows - 1, 0), InstanceColour(3));     // bottom left
  EXPECT_EQ(m.at<cv::Vec3b>(m.rows - 1, m.cols - 1), kBackground);  // rear right: empty
  // With T = 1 the only frame is the present: no fading.
  EXPECT_EQ(FadeAlpha(0, 1, 0.65), 0.0);
}

TEST(BevRender, SoftMapBlendsByItsValue) {
  at::Tensor instance = at::zeros({kT, kX, kY}, at::kInt);
  at::Tensor hdmap = at::zeros({2, kX, kY}, at::kFloat);
  hdmap[0][10][10] = 0.5f;  // half-confident drivable area over white
  hdmap[0][11][10] = 3.0f;  // clamped to 1
  BevRenderOptions o = Options();
  o.draw_ego = false;
  const cv::Mat m = RoundTrip(RenderBev(instance, hdmap, at::Tensor(), o), "softmap");
  // (255 + 226) / 2 = 240.5 -> 241 on every channel.
  EXPECT_EQ(CellColour(m, kX - 1 - 10, kY - 1 - 10), cv::Vec3b(241, 241, 241));
  EXPECT_EQ(CellColour(m, kX - 1 - 11, kY - 1 - 10), kDrivable);
}

TEST(BevRender, FlowArrowPointsForwardFromTheInstanceCentre) {
  // Id 5 on the 3x3 block around grid cell (20, 10), moving 4 cells forward per frame; one
  // cell carries the labels' ignore value, which must not move the mean.
  at::Tensor instance = at::zeros({1, kX, kY}, at::kInt);
  at::Tensor flow = at::full({1, 2, kX, kY}, 255.0f);
  for (int i = 19; i <= 21; ++i) {
    for (int j = 9; j <= 11; ++j) {
      instance[0][i][j] = 5;
      flow[0][0][i][j] = 4.0f;
      flow[0][1][i][j] = 0.0f;
    }
  }
  flow[0][0][21][11] = 255.0f;
  flow[0][1][21][11] = 255.0f;
  BevRenderOptions o = Options();
  o.draw_ego = false;
  o.flow_arrows = true;
  const cv::Mat with = RoundTrip(RenderBev(instance, at::Tensor(), flow, o), "flow");
  o.flow_arrows = false;
  const cv::Mat without = RoundTrip(RenderBev(instance, at::Tensor(), flow, o), "noflow");
  // Centre: picture cell (19, 19), pixel (58.5, 58.5); the arrow runs up to y = 58.5 - 12 =
  // 46.5. The block covers pixel rows 54..62, so rows 48..53 on columns 58/59 are the shaft.
  const cv::Vec3b c = InstanceColour(5);
  const cv::Vec3b shaft(c[0] / 2, c[1] / 2, c[2] / 2);
  for (int y = 48; y <= 53; ++y) {
    EXPECT_TRUE(with.at<cv::Vec3b>(y, 58) == shaft || with.at<cv::Vec3b>(y, 59) == shaft) << "row " << y;
    EXPECT_EQ(without.at<cv::Vec3b>(y, 58), kBackground);
    EXPECT_EQ(without.at<cv::Vec3b>(y, 59), kBackground);
  }
  // Nothing below the block: the arrow points forward, not backward.
  for (int y = 63; y < 75; ++y) EXPECT_EQ(with.at<cv::Vec3b>(y, 58), kBackground) << "row " << y;
}

TEST(BevRender, ColoursAreStableAndSpread) {
  EXPECT_EQ(InstanceColour(42), InstanceColour(42));
  std::set<std::array<uint8_t, 3>> distinct;
  for (int id = 1; id <= 12; ++id) {
    const cv::Vec3b c = InstanceColour(id);
    distinct.insert({c[0], c[1], c[2]});
    EXPECT_FALSE(c[0] == c[1] && c[1] == c[2]) << "id " << id << " is grey";
  }
  EXPECT_GE(distinct.size(), 6u);
}

TEST(BevRender, RejectsMismatchedShapes) {
  const at::Tensor instance = at::zeros({kT, kX, kY}, at::kInt);
  EXPECT_THROW(RenderBev(instance, at::zeros({2, kX + 1, kY}, at::kByte), at::Tensor(), Options()),
               std::invalid_argument);
  BevRenderOptions o = Options();
  o.flow_arrows = true;
  EXPECT_THROW(RenderBev(instance, at::Tensor(), at::zeros({kT, 2, kX, kY - 1}), o), std::invalid_argument);
  EXPECT_THROW(RenderBev(at::zeros({kT, kX, kY}), at::Tensor(), at::Tensor(), Options()), std::invalid_argument);
  o.cell_pixels = 0;
  EXPECT_THROW(RenderBev(instance, at::Tensor(), at::Tensor(), o), std::invalid_argument);
}

TEST(BevRender, BlankPanelIsBackgroundWithText) {
  const cv::Mat m = RoundTrip(BlankPanel(60, 200, "no ground truth"), "blank");
  ASSERT_EQ(m.size(), cv::Size(200, 60));
  EXPECT_EQ(m.at<cv::Vec3b>(2, 2), kBackground);
  int dark = 0;
  for (int c = 0; c < m.cols; ++c) dark += m.at<cv::Vec3b>(30, c)[0] < 200;
  EXPECT_GT(dark, 5);  // the text runs through the middle row
}

}  // namespace
}  // namespace tbp::visualize
