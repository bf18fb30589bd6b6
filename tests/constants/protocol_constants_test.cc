// FIERY's evaluation protocol, constant by constant: each value the labels, the post-processing
// and the metrics depend on is pinned here, at its default (struct, proto option and function
// argument alike) and, where it is discrete, at every level it takes, so that changing it fails
// a test that names it. Each test says who fixes the value: FIERY's code (the protocol
// TBP-Former reports in), the nuScenes devkit, or the TBP-Former paper. The formulas behind the
// constants (TC1..TC17 of docs/evaluation.md) have their own suites; these tests only move
// when a constant does.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <string>
#include <vector>

#include "data/labels/box_raster.h"
#include "data/labels/dataset_labels.h"
#include "data/labels/grid_warp.h"
#include "data/labels/instance_targets.h"
#include "data/labels/label_builder.h"
#include "data/nuscenes/windows.h"
#include "eval/metrics/tensor_metrics.h"
#include "eval/postprocess/instance_postprocess.h"
#include "geometry/bev_grid.h"
#include "stages/labels/labels_options.pb.h"
#include "stages/metrics/metrics_options.pb.h"
#include "stages/postprocess/postprocess_options.pb.h"

namespace tbp {
namespace {

labels::LabelBox Box(const std::string& token, double x, double y, double length, double width,
                     const std::string& category = "vehicle.car", int visibility = 4) {
  labels::LabelBox b;
  b.instance_token = token;
  b.category = category;
  b.visibility = visibility;
  b.center = {x, y, 0.8};
  b.wlh = {width, length, 1.6};
  return b;
}

// A still window of FIERY's length (3 past frames including the present, 4 future: 7, present
// at index 2) with the same boxes in every frame and the ego at the origin.
std::vector<labels::LabelFrame> StillWindow(const std::vector<labels::LabelBox>& boxes) {
  std::vector<labels::LabelFrame> frames(7);
  for (auto& f : frames) f.boxes = boxes;
  return frames;
}

// --- Labels ------------------------------------------------------------------------------------

// nuScenes' visibility table: tokens 1..4 are the levels "v0-40", "v40-60", "v60-80" and
// "v80-100" (share of the object visible in the camera images). FIERY reads the token, tbp the
// level string (the same on nuScenes); an annotation without one counts as fully visible (tbp's
// choice: the devkit always gives one).
TEST(ProtocolConstants, VisibilityLevelOfEveryNuScenesLevel) {
  EXPECT_EQ(labels::VisibilityLevel("v0-40"), 1);
  EXPECT_EQ(labels::VisibilityLevel("v40-60"), 2);
  EXPECT_EQ(labels::VisibilityLevel("v60-80"), 3);
  EXPECT_EQ(labels::VisibilityLevel("v80-100"), 4);
  EXPECT_EQ(labels::VisibilityLevel(""), 4);
}

// FIERY (FILTER_INVISIBLE_VEHICLES, on in its baseline config) drops the boxes of visibility
// token 1 and keeps 2, 3 and 4, per frame; --keep-invisible keeps all four.
TEST(ProtocolConstants, InvisibleFilterDropsLevelOneAndKeepsTwoThreeAndFour) {
  for (int level = 1; level <= 4; ++level) {
    const labels::LabelBox box = Box("b", 10, 0, 4, 2, "vehicle.car", level);
    EXPECT_EQ(labels::CountsAsVehicle(box, /*filter_invisible=*/true), level != 1) << "visibility " << level;
    EXPECT_TRUE(labels::CountsAsVehicle(box, /*filter_invisible=*/false)) << "visibility " << level;
  }
  // And the labels' default filters: built with LabelOptions{}, a box of each level at its own
  // place, only levels 2..4 are labelled, with ids by first appearance.
  const std::vector<labels::LabelBox> boxes = {
      Box("v1", 10, -10, 4, 2, "vehicle.car", 1), Box("v2", 10, 0, 4, 2, "vehicle.car", 2),
      Box("v3", 10, 10, 4, 2, "vehicle.car", 3), Box("v4", -10, 0, 4, 2, "vehicle.car", 4)};
  auto built = labels::BuildLabels(StillWindow(boxes), 2, labels::LabelOptions{});
  ASSERT_TRUE(built.ok()) << built.status();
  const auto& inst = built->instance;  // [5, 200, 200]
  auto at = [&](int row, int col) { return inst.values[static_cast<size_t>(row) * 200 + col]; };
  EXPECT_EQ(at(120, 80), 0) << "visibility 1 (x 10 m, y -10 m) is filtered";
  EXPECT_EQ(at(120, 100), 1) << "visibility 2";
  EXPECT_EQ(at(120, 120), 2) << "visibility 3";
  EXPECT_EQ(at(80, 100), 3) << "visibility 4";
}

// FIERY keeps an annotation when its category name contains "vehicle": every one of nuScenes'
// ten vehicle classes (parked ones, bicycles and motorcycles included) and none of the other
// thirteen of the devkit's 23 categories.
TEST(ProtocolConstants, VehiclesAreEveryNuScenesVehicleCategoryAndNothingElse) {
  const std::vector<std::string> vehicles = {
      "vehicle.car",     "vehicle.truck",        "vehicle.bus.bendy",           "vehicle.bus.rigid",
      "vehicle.trailer", "vehicle.construction", "vehicle.emergency.ambulance", "vehicle.emergency.police",
      "vehicle.bicycle", "vehicle.motorcycle"};
  const std::vector<std::string> others = {"human.pedestrian.adult",
                                           "human.pedestrian.child",
                                           "human.pedestrian.wheelchair",
                                           "human.pedestrian.stroller",
                                           "human.pedestrian.personal_mobility",
                                           "human.pedestrian.police_officer",
                                           "human.pedestrian.construction_worker",
                                           "animal",
                                           "movable_object.barrier",
                                           "movable_object.trafficcone",
                                           "movable_object.pushable_pullable",
                                           "movable_object.debris",
                                           "static_object.bicycle_rack"};
  for (const std::string& c : vehicles) EXPECT_TRUE(labels::CountsAsVehicle(Box("b", 0, 0, 4, 2, c), true)) << c;
  for (const std::string& c : others) EXPECT_FALSE(labels::CountsAsVehicle(Box("b", 0, 0, 4, 2, c), true)) << c;
}

// FIERY's grid and the paper's: x and y in [-50, 50) m at 0.5 m, 200 x 200 cells, the first
// cell's centre at -49.75 m; the warp normalises by the half extent, 50 m.
TEST(ProtocolConstants, GridIsTwoHundredCellsOfHalfAMetreAroundTheEgo) {
  const geometry::BevGrid grid;
  EXPECT_EQ(grid.rows(), 200);
  EXPECT_EQ(grid.cols(), 200);
  for (const geometry::BevAxis& axis : {grid.x, grid.y}) {
    EXPECT_DOUBLE_EQ(axis.min, -50.0);
    EXPECT_DOUBLE_EQ(axis.max, 50.0);
    EXPECT_DOUBLE_EQ(axis.resolution, 0.5);
    EXPECT_DOUBLE_EQ(axis.CellCentre(0), -49.75);
    EXPECT_DOUBLE_EQ(axis.CellCentre(199), 49.75);
    EXPECT_DOUBLE_EQ(axis.half_extent(), 50.0);
  }
  const labels::LabelOptions options;
  EXPECT_EQ(options.grid.rows(), 200);
  EXPECT_EQ(options.grid.cols(), 200);
  EXPECT_DOUBLE_EQ(options.grid.x.resolution, 0.5);
}

// FIERY's labels put a metric point on pixel round((x + 50) / 0.5) with numpy's round, half to
// even: 0.25 m is 100.5 -> 100, 0.75 m is 101.5 -> 102, -0.25 m is 99.5 -> 100.
TEST(ProtocolConstants, LabelLatticeRoundsHalfToEven) {
  const geometry::BevAxis axis;
  EXPECT_EQ(axis.Lattice(0.0), 100);
  EXPECT_EQ(axis.Lattice(0.25), 100);
  EXPECT_EQ(axis.Lattice(0.75), 102);
  EXPECT_EQ(axis.Lattice(-0.25), 100);
  EXPECT_EQ(axis.Lattice(-0.75), 98);
  // A box from x = 0.25 to 4.75 m lands on rows 100 (a tie, down) to 110 (a tie, up): floor
  // would give 100..109 and rounding half away from zero 101..110.
  labels::LabelFrame frame;
  frame.boxes = {Box("a", 2.5, 0, /*length=*/4.5, /*width=*/2)};
  labels::InstanceIds ids;
  const cv::Mat m = labels::RasterizeInstances(frame, geometry::BevGrid{}, true, &ids);
  int first = -1, last = -1;
  for (int r = 0; r < m.rows; ++r) {
    if (m.at<int>(r, 100) == 0) continue;
    if (first < 0) first = r;
    last = r;
  }
  EXPECT_EQ(first, 100);
  EXPECT_EQ(last, 110);
}

// FIERY's centre heatmap: exp(-d^2 / sigma^2) with sigma = 3 pixels (the divisor is sigma^2,
// not 2 sigma^2), in labels built with the default options.
TEST(ProtocolConstants, CentreSigmaIsThreePixelsInBuiltLabels) {
  EXPECT_DOUBLE_EQ(labels::LabelOptions{}.centre_sigma, 3.0);
  // A car 4 m x 2 m at x = 10 m covers rows 116..124 and cols 98..102: centre (120, 100).
  auto built = labels::BuildLabels(StillWindow({Box("car", 10, 0, 4, 2)}), 2, labels::LabelOptions{});
  ASSERT_TRUE(built.ok()) << built.status();
  auto heat = [&](int row, int col) { return built->centerness.values[static_cast<size_t>(row) * 200 + col]; };
  EXPECT_FLOAT_EQ(heat(120, 100), 1.0f);
  EXPECT_NEAR(heat(121, 100), std::exp(-1.0 / 9.0), 1e-6);
  EXPECT_NEAR(heat(120, 102), std::exp(-4.0 / 9.0), 1e-6);
  EXPECT_NEAR(heat(123, 104), std::exp(-25.0 / 9.0), 1e-6);
}

// FIERY's IGNORE_INDEX: offsets off the instances and flows where nothing is known are 255.
TEST(ProtocolConstants, IgnoreValueOfOffsetAndFlowIs255) {
  EXPECT_EQ(labels::kIgnore, 255.0f);
  auto built = labels::BuildLabels(StillWindow({Box("car", 10, 0, 4, 2)}), 2, labels::LabelOptions{});
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_EQ(built->offset.values[0], 255.0f) << "offset row channel at background pixel (0, 0)";
  EXPECT_EQ(built->flow.values[0], 255.0f) << "flow at background pixel (0, 0)";
  const size_t last_frame_flow = static_cast<size_t>(4) * 2 * 200 * 200 + 120 * 200 + 100;
  EXPECT_EQ(built->flow.values[last_frame_flow], 255.0f) << "the last frame's flow is unknown";
}

// FIERY's warp normalises each axis by its own half extent E (theta's translations ty / E_y and
// -tx / E_x): on a grid of 40 rows x 20 columns of 0.5 m (E_x 10 m, E_y 5 m) a forward motion of
// 1 m still moves content 2 rows, and a lateral one of 1 m 2 columns (to the right, FIERY's sign).
TEST(ProtocolConstants, FieryWarpNormalisesEachAxisByItsOwnHalfExtent) {
  geometry::BevGrid grid;
  grid.x = {-10.0, 10.0, 0.5};
  grid.y = {-5.0, 5.0, 0.5};
  auto lands = [&](const labels::Pose6& motion) {  // where input cell (24, 10) ends up
    const labels::NearestWarp warp(motion, grid, labels::WarpMode::kFieryExact);
    for (int r = 0; r < grid.rows(); ++r) {
      for (int c = 0; c < grid.cols(); ++c) {
        if (warp.source(r, c) == 24 * grid.cols() + 10) return std::make_pair(r, c);
      }
    }
    return std::make_pair(-1, -1);
  };
  EXPECT_EQ(lands({1, 0, 0, 0, 0, 0}), std::make_pair(26, 10));
  EXPECT_EQ(lands({0, 1, 0, 0, 0, 0}), std::make_pair(24, 8));
}

// The TBP-Former paper (FIERY's setting): 3 input frames (1 s at 2 Hz, the present included) and
// 4 future ones (2 s); labels and metrics cover the present and the futures, 5 frames.
TEST(ProtocolConstants, WindowIsThreeFramesOfPastAndFourOfFuture) {
  const nuscenes::WindowSpec spec;
  EXPECT_EQ(spec.past, 3);
  EXPECT_EQ(spec.future, 4);
  const LabelsNodeOptions& node = LabelsNodeOptions::default_instance();
  EXPECT_EQ(node.past_frames(), 3);
  EXPECT_EQ(node.future_frames(), 4);
  auto built = labels::BuildLabels(StillWindow({Box("car", 10, 0, 4, 2)}), 2, labels::LabelOptions{});
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_EQ(built->segmentation.shape, (std::vector<int64_t>{5, 200, 200}));
}

// The in-graph labels default to FIERY's protocol: its warp and its visibility filter.
TEST(ProtocolConstants, LabelsNodeDefaultsAreFieryS) {
  const LabelsNodeOptions& node = LabelsNodeOptions::default_instance();
  EXPECT_EQ(node.warp(), LabelsNodeOptions::FIERY);
  EXPECT_FALSE(node.keep_invisible());
  const labels::LabelOptions options;
  EXPECT_EQ(options.warp, labels::WarpMode::kFieryExact);
  EXPECT_TRUE(options.filter_invisible);
}

// --- Post-processing ---------------------------------------------------------------------------

// FIERY's post-processing constants: a centre needs heat > 0.1 after a 3 x 3 max-pool NMS, at
// most 100 centres, and consecutive frames match when closer than 3 pixels. The struct the code
// uses and the node's proto options must both say so.
TEST(ProtocolConstants, PostprocessDefaultsAreFieryS) {
  const eval::PostprocessParams params;
  EXPECT_DOUBLE_EQ(params.centre_threshold, 0.1);
  EXPECT_EQ(params.nms_kernel, 3);
  EXPECT_EQ(params.max_centres, 100);
  EXPECT_DOUBLE_EQ(params.match_threshold_px, 3.0);
  EXPECT_EQ(params.future, eval::PostprocessParams::FutureInstances::kPerFrame);
  const PostprocessOptions& options = PostprocessOptions::default_instance();
  EXPECT_FLOAT_EQ(options.centre_threshold(), 0.1f);
  EXPECT_EQ(options.nms_kernel(), 3);
  EXPECT_EQ(options.max_centres(), 100);
  EXPECT_FLOAT_EQ(options.match_threshold_px(), 3.0f);
  EXPECT_EQ(options.future_instances(), PostprocessOptions::PER_FRAME);
}

// Two centres two cells apart both survive FIERY's 3 x 3 NMS (a 5 x 5 window would keep one),
// and one cell apart only the higher one does.
TEST(ProtocolConstants, NmsWindowIsThreeByThreeByDefault) {
  at::Tensor heat = at::zeros({9, 9});
  heat[4][2] = 0.9;
  heat[4][4] = 0.8;  // two cells right of the first
  heat[2][6] = 0.7;
  heat[2][7] = 0.6;  // next to the third: suppressed
  const std::vector<eval::Centre> centres = eval::FindCentres(heat);
  ASSERT_EQ(centres.size(), 3u);
  EXPECT_EQ(centres[0], eval::Centre(2, 6));
  EXPECT_EQ(centres[1], eval::Centre(4, 2));
  EXPECT_EQ(centres[2], eval::Centre(4, 4));
}

// The temporal match threshold at its default: a distance of 2.99 px keeps the id, 3.0 px
// (strictly not below 3) gives a new one. One instance at (5, 5), moved by a flow of 0.01 along
// the axis or not moved at all; the next frame's instance sits 3 cells further along that axis
// (rows: flow channel 0, columns: channel 1), so the flow's sign matters too.
TEST(ProtocolConstants, TemporalMatchNeedsLessThanThreePixelsByDefault) {
  for (const int axis : {0, 1}) {
    for (const bool far : {false, true}) {
      at::Tensor raw = at::zeros({2, 12, 12}, at::kInt);
      raw[0][5][5] = 1;
      if (axis == 0) raw[1][8][5] = 1;
      if (axis == 1) raw[1][5][8] = 1;
      at::Tensor flow = at::zeros({2, 2, 12, 12});
      flow[0][axis][5][5] = far ? 0.0 : 0.01;
      const at::Tensor consistent = eval::MakeTemporallyConsistent(raw, flow);
      const int id = axis == 0 ? consistent[1][8][5].item<int>() : consistent[1][5][8].item<int>();
      EXPECT_EQ(id, far ? 2 : 1) << (axis == 0 ? "rows: " : "columns: ")
                                 << (far ? "3.0 px apart: a new id" : "2.99 px apart: the same id");
    }
  }
}

// --- Metrics -----------------------------------------------------------------------------------

at::Tensor Row(int64_t length, int64_t first, int64_t count, int32_t id) {
  at::Tensor m = at::zeros({1, 1, length}, at::kInt);
  m[0][0].slice(0, first, first + count).fill_(id);
  return m;
}

eval::MetricCounts Score(const at::Tensor& pred, const at::Tensor& gt, const eval::MetricOptions& options = {}) {
  return eval::ScoreSample(pred, (pred > 0).to(at::kByte), gt, (gt > 0).to(at::kByte), options);
}

// FIERY's VPQ matches a predicted and a true instance when their IoU is strictly above 0.5:
// on one 40-cell row, a true instance of 20 cells against predictions of 10, 11 and 12 of them
// (IoU 0.50, 0.55, 0.60): only the first is no match.
TEST(ProtocolConstants, VpqMatchNeedsIoUStrictlyAboveOneHalf) {
  for (const int64_t overlap : {10, 11, 12}) {
    const eval::MetricCounts c = Score(Row(40, 0, overlap, 1), Row(40, 0, 20, 1));
    const double iou = overlap / 20.0;
    EXPECT_EQ(c.long_range.pq_tp, overlap > 10 ? 1 : 0) << "IoU " << iou;
    EXPECT_NEAR(c.long_range.pq_iou_sum, overlap > 10 ? iou : 0.0, 1e-12) << "IoU " << iou;
  }
}

// FIERY's ranges: the short range is the central 30 m x 30 m of the same grid, rows and
// columns 70..129 of 200 at 0.5 m; the long range is the whole 100 m grid. The defaults of the
// metrics, of their node and of the tiny 50 x 50 grid of 1 m (cells 10..39); on a grid that is
// not square each axis is centred on its own (tbp's generalisation: FIERY's grid is square).
TEST(ProtocolConstants, ShortRangeIsTheCentralThirtyMetres) {
  const eval::MetricOptions options;
  EXPECT_DOUBLE_EQ(options.resolution, 0.5);
  EXPECT_DOUBLE_EQ(options.short_range_m, 30.0);
  const MetricsNodeOptions& node = MetricsNodeOptions::default_instance();
  EXPECT_DOUBLE_EQ(node.resolution(), 0.5);
  EXPECT_DOUBLE_EQ(node.short_range_m(), 30.0);
  const eval::CropWindow paper = eval::ShortRangeCrop(200, 200, options);
  EXPECT_EQ(paper.row0, 70);
  EXPECT_EQ(paper.rows, 60);
  EXPECT_EQ(paper.col0, 70);
  EXPECT_EQ(paper.cols, 60);
  // On a grid longer than wide (200 x 100 cells) each axis is centred on its own: rows 70..129,
  // columns 20..79.
  const eval::CropWindow oblong = eval::ShortRangeCrop(200, 100, options);
  EXPECT_EQ(oblong.row0, 70);
  EXPECT_EQ(oblong.rows, 60);
  EXPECT_EQ(oblong.col0, 20);
  EXPECT_EQ(oblong.cols, 60);
  eval::MetricOptions tiny;
  tiny.resolution = 1.0;
  const eval::CropWindow tiny_crop = eval::ShortRangeCrop(50, 50, tiny);
  EXPECT_EQ(tiny_crop.row0, 10);
  EXPECT_EQ(tiny_crop.rows, 30);
  // Scored with the defaults: a vehicle cell at row 69 counts in the long range only, one at
  // row 70 in both.
  for (const int64_t row : {69, 70, 129, 130}) {
    at::Tensor gt = at::zeros({1, 200, 200}, at::kInt);
    gt[0][row][100] = 1;
    const eval::MetricCounts c = Score(gt.clone(), gt, options);
    const bool inside = row >= 70 && row <= 129;
    EXPECT_EQ(c.short_range.iou_tp, inside ? 1 : 0) << "row " << row;
    EXPECT_EQ(c.long_range.iou_tp, 1) << "row " << row;
  }
}

// FIERY's VPQ pools its counts over the dataset, den = max(TP + FP/2 + FN/2, 1), instead of
// averaging per-sample values: a perfect sample (VPQ 1) and one with a single miss (VPQ 0)
// give 1 / (1 + 0.5) = 2/3, not 1/2; an empty range scores 0, not NaN.
TEST(ProtocolConstants, VpqPoolsCountsOverSamples) {
  eval::MetricCounts total = Score(Row(10, 0, 4, 1), Row(10, 0, 4, 1));
  total.Add(Score(Row(10, 0, 0, 0), Row(10, 0, 4, 1)));
  const eval::MetricValues v = eval::Finalize(total);
  EXPECT_NEAR(v.vpq_long, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(v.iou_long, 0.5, 1e-12);
  const eval::MetricValues empty = eval::Finalize(Score(Row(10, 0, 0, 0), Row(10, 0, 0, 0)));
  EXPECT_EQ(empty.vpq_long, 0.0);
  EXPECT_EQ(empty.iou_long, 0.0);
  EXPECT_EQ(empty.vsq_long, 0.0);
}

}  // namespace
}  // namespace tbp
