// Label generation: the protocol's numeric cases (docs/evaluation.md TC14, TC14b, TC15) and
// whole windows built from boxes and poses with hand-computed outcomes.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>

#include "data/labels/box_raster.h"
#include "data/labels/ego_motion.h"
#include "data/labels/instance_targets.h"
#include "data/labels/label_tensors.h"
#include "geometry/rigid.h"
#include "tests/labels/torch_warp_reference.h"

namespace tbp::labels {
namespace {

cv::Mat Instance(int rows, int cols, int r0, int r1, int c0, int c1, int id = 1) {
  cv::Mat m = cv::Mat::zeros(rows, cols, CV_32S);
  m(cv::Range(r0, r1 + 1), cv::Range(c0, c1 + 1)).setTo(id);
  return m;
}

TEST(TargetsTest, TC14CentreHeatmapAndOffset) {
  cv::Mat inst = Instance(7, 7, 2, 3, 2, 4);
  Centres c = InstanceCentres(inst);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[1], std::make_pair(2.0, 3.0)) << "mean row 2.5 rounds half-to-even to 2";
  cv::Mat heat = CentreHeatmap(inst, c, 3.0);
  EXPECT_FLOAT_EQ(heat.at<float>(2, 3), 1.0f);
  EXPECT_NEAR(heat.at<float>(3, 3), 0.894839, 1e-6);
  EXPECT_NEAR(heat.at<float>(0, 0), 0.235877, 1e-6);
  VectorPlanes offset = OffsetTarget(inst, c);
  EXPECT_EQ(offset[0].at<float>(3, 4), -1);
  EXPECT_EQ(offset[1].at<float>(3, 4), -1);
  EXPECT_EQ(offset[0].at<float>(0, 0), 255);
  EXPECT_EQ(offset[1].at<float>(0, 0), 255);
}

TEST(TargetsTest, TC14bRoundsHalfToEvenUpwardsFromOdd) {
  Centres c = InstanceCentres(Instance(7, 7, 3, 4, 3, 3));
  EXPECT_EQ(c[1], std::make_pair(4.0, 3.0)) << "mean row 3.5 rounds half-to-even to 4";
}

TEST(TargetsTest, TC15FlowWithIdentityEgoMotion) {
  cv::Mat t0 = Instance(7, 7, 2, 3, 2, 3);
  cv::Mat t1 = Instance(7, 7, 2, 3, 4, 5);
  VectorPlanes flow = FlowTarget(t0, InstanceCentres(t0), t1);
  EXPECT_EQ(flow[0].at<float>(2, 2), 0);
  EXPECT_EQ(flow[1].at<float>(2, 2), 2);
  EXPECT_EQ(flow[1].at<float>(3, 3), 2);
  EXPECT_EQ(flow[0].at<float>(0, 0), 255) << "background is ignore";
  VectorPlanes gone = FlowTarget(t0, InstanceCentres(t0), cv::Mat::zeros(7, 7, CV_32S));
  EXPECT_EQ(gone[1].at<float>(2, 2), 255) << "an instance that vanishes gets no flow";
}

LabelBox Car(const std::string& token, double x, double y, double length = 4, double width = 2,
             const std::string& category = "vehicle.car", int visibility = 4) {
  LabelBox b;
  b.instance_token = token;
  b.category = category;
  b.visibility = visibility;
  b.center = {x, y, 0.8};
  b.wlh = {width, length, 1.6};
  return b;
}

Eigen::Matrix4d EgoAt(double x, double y, double yaw = 0) {
  return geometry::PoseMatrix({x, y, 0}, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())));
}

TEST(RasterTest, ABoxFromZeroToFourMetresFillsNineRows) {
  LabelFrame frame;
  frame.boxes = {Car("a", 2.0, 0.0, /*length=*/4, /*width=*/2)};
  InstanceIds ids;
  cv::Mat m = RasterizeInstances(frame, geometry::BevGrid{}, true, &ids);
  int rows_hit = 0, cols_hit = 0;
  for (int r = 0; r < m.rows; ++r) rows_hit += m.at<int>(r, 100) > 0;
  for (int c = 0; c < m.cols; ++c) cols_hit += m.at<int>(104, c) > 0;
  EXPECT_EQ(rows_hit, 9) << "x in [0, 4] m -> lattice rows 100..108";
  EXPECT_EQ(cols_hit, 5) << "y in [-1, 1] m -> lattice cols 98..102";
  EXPECT_EQ(m.at<int>(100, 98), 1);
  EXPECT_EQ(m.at<int>(108, 102), 1);
  EXPECT_EQ(m.at<int>(109, 100), 0);
}

TEST(RasterTest, OnlyVisibleVehiclesCountAndIdsFollowFirstAppearance) {
  LabelFrame frame;
  frame.boxes = {Car("ped", 10, 0, 1, 1, "human.pedestrian.adult"), Car("hidden", -10, 0, 4, 2, "vehicle.car", 1),
                 Car("truck", 0, 10, 8, 3, "vehicle.truck"), Car("car", 0, -10)};
  InstanceIds ids;
  cv::Mat m = RasterizeInstances(frame, geometry::BevGrid{}, /*filter_invisible=*/true, &ids);
  EXPECT_EQ(ids.size(), 2u);
  EXPECT_EQ(ids["truck"], 1);
  EXPECT_EQ(ids["car"], 2);
  EXPECT_EQ(m.at<int>(120, 100), 0) << "pedestrians are not labelled";
  EXPECT_EQ(m.at<int>(80, 100), 0) << "visibility 1 is filtered";
  InstanceIds all;
  cv::Mat unfiltered = RasterizeInstances(frame, geometry::BevGrid{}, /*filter_invisible=*/false, &all);
  EXPECT_EQ(unfiltered.at<int>(80, 100), 1) << "kept without the filter, and then first in order";
}

TEST(RasterTest, BoxesAreRasterisedInTheYawOnlyEgoFrame) {
  // Ego at (100, 50) facing +y (yaw 90 deg); a car 10 m ahead of it is at global (100, 60).
  LabelFrame frame;
  frame.ego_pose = EgoAt(100, 50, M_PI / 2);
  frame.boxes = {Car("a", 100, 60, 2, 2)};
  InstanceIds ids;
  cv::Mat m = RasterizeInstances(frame, geometry::BevGrid{}, true, &ids);
  EXPECT_EQ(m.at<int>(120, 100), 1) << "10 m forward = lattice row 120";
  EXPECT_EQ(m.at<int>(100, 100), 0);
}

// A window of 3 past + present + ... as FIERY: 7 frames, present index 2.
std::vector<LabelFrame> Window(double ego_speed, double car_speed) {
  std::vector<LabelFrame> frames(7);
  for (int t = 0; t < 7; ++t) {
    frames[t].ego_pose = EgoAt(ego_speed * t, 0);
    frames[t].boxes = {Car("moving", 20 + car_speed * t, 5), Car("parked", 15, -8)};
    if (t == 0) frames[t].boxes.push_back(Car("past_only", -20, 0));
  }
  return frames;
}

TEST(LabelBuilderTest, ShapesIdsAndWarpIntoThePresentFrame) {
  LabelOptions options;
  auto labels = BuildLabelTensors(Window(/*ego=*/2.0, /*car=*/1.0), /*present=*/2, options);
  ASSERT_TRUE(labels.ok()) << labels.status();
  EXPECT_EQ(labels->segmentation.sizes(), (std::vector<int64_t>{5, 200, 200}));
  EXPECT_EQ(labels->segmentation.scalar_type(), at::kByte);
  EXPECT_EQ(labels->instance.scalar_type(), at::kInt);
  EXPECT_EQ(labels->centerness.sizes(), (std::vector<int64_t>{5, 1, 200, 200}));
  EXPECT_EQ(labels->offset.sizes(), (std::vector<int64_t>{5, 2, 200, 200}));
  EXPECT_EQ(labels->flow.sizes(), (std::vector<int64_t>{5, 2, 200, 200}));
  // Ids by first appearance over the whole window: moving 1, parked 2, past_only 3.
  at::Tensor present = labels->instance[0];
  // The parked car is static in the world: in the present frame it stays put in every
  // future frame, whatever the ego does (straight driving: FIERY and rigid agree).
  const auto parked = present.eq(2);
  ASSERT_GT(parked.sum().item<int64_t>(), 0);
  for (int k = 1; k < 5; ++k) {
    EXPECT_TRUE(at::equal(labels->instance[k].eq(2), parked)) << "future frame " << k;
  }
  // The moving car advances 1 m = 2 rows per frame in the present frame.
  const auto rows_of = [](const at::Tensor& mask) {
    return at::nonzero(mask).select(1, 0).to(at::kDouble).mean().item<double>();
  };
  const double r0 = rows_of(present.eq(1));
  for (int k = 1; k < 5; ++k) EXPECT_NEAR(rows_of(labels->instance[k].eq(1)) - r0, 2.0 * k, 1e-9) << k;
  // Its flow label at the present frame: +2 rows (1 m), 0 cols, on its pixels; parked: 0.
  const auto moving_px = at::nonzero(present.eq(1))[0];
  const int64_t r = moving_px[0].item<int64_t>(), c = moving_px[1].item<int64_t>();
  EXPECT_EQ(labels->flow[0][0][r][c].item<float>(), 2);
  EXPECT_EQ(labels->flow[0][1][r][c].item<float>(), 0);
  EXPECT_EQ(labels->flow[4][0][r][c].item<float>(), 255) << "the last frame has no flow";
  EXPECT_EQ(labels->segmentation.sum().item<int64_t>(), labels->instance.gt(0).sum().item<int64_t>());
}

TEST(LabelBuilderTest, VectorTargetsAreIgnoredWhereTheWarpReachesBeyondTheGrid) {
  // The ego drives 2 m (4 rows) forward per frame: in the present frame, future frame k's last
  // 4k rows behind the ego lie beyond the grid as it was at frame k, where nothing is known.
  auto labels = BuildLabelTensors(Window(/*ego=*/2.0, /*car=*/1.0), /*present=*/2, LabelOptions());
  ASSERT_TRUE(labels.ok()) << labels.status();
  EXPECT_TRUE(labels->flow[4].eq(255).all().item<bool>()) << "the last frame has no flow anywhere";
  for (int k = 1; k < 5; ++k) {
    const at::Tensor beyond = labels->offset[k].narrow(1, 0, 4 * k);
    EXPECT_TRUE(beyond.eq(255).all().item<bool>()) << "offset of frame " << k;
    EXPECT_TRUE(labels->flow[k].narrow(1, 0, 4 * k).eq(255).all().item<bool>()) << "flow of frame " << k;
    EXPECT_TRUE(labels->segmentation[k].narrow(0, 0, 4 * k).eq(0).all().item<bool>())
        << "masks keep the protocol's zeros there";
    // Every target that is not ignored lies on a vehicle, as in the present frame.
    const at::Tensor known = labels->flow[k][0].ne(255);
    EXPECT_TRUE(labels->instance[k].gt(0).masked_select(known).all().item<bool>()) << "frame " << k;
  }
}

TEST(LabelBuilderTest, FieryAndRigidWarpsDifferWhenTheEgoMovesSideways) {
  std::vector<LabelFrame> frames = Window(0, 0);
  for (int t = 0; t < 7; ++t) frames[t].ego_pose = EgoAt(0, 1.0 * t);  // drifting left
  LabelOptions fiery, rigid;
  rigid.warp = WarpMode::kRigid;
  auto a = BuildLabelTensors(frames, 2, fiery);
  auto b = BuildLabelTensors(frames, 2, rigid);
  ASSERT_TRUE(a.ok() && b.ok());
  // Static cars must stay put in the present frame under the rigid warp ...
  EXPECT_TRUE(at::equal(b->instance[4], b->instance[0]));
  // ... while FIERY's lateral sign quirk moves them 2 px per frame the wrong way.
  EXPECT_FALSE(at::equal(a->instance[4], a->instance[0]));
}

TEST(LabelBuilderTest, TheArraysAndTheirTensorsHoldTheSameValues) {
  // The torch-free arrays are what the tensors copy: same shapes, same values.
  auto arrays = BuildLabels(Window(2.0, 1.0), 2, LabelOptions{});
  auto tensors = BuildLabelTensors(Window(2.0, 1.0), 2, LabelOptions{});
  ASSERT_TRUE(arrays.ok() && tensors.ok());
  EXPECT_EQ(arrays->instance.shape, (std::vector<int64_t>{5, 200, 200}));
  EXPECT_EQ(arrays->instance.values.size(), 5u * 200 * 200);
  EXPECT_EQ(arrays->flow.values.size(), 5u * 2 * 200 * 200);
  EXPECT_TRUE(at::equal(ToTensor(arrays->instance), tensors->instance));
  EXPECT_TRUE(at::equal(ToTensor(arrays->flow), tensors->flow));
  EXPECT_TRUE(at::equal(ToTensor(arrays->segmentation), tensors->instance.gt(0).to(at::kByte)));
}

TEST(LabelBuilderTest, FutureInstancesEqualTheLibTorchWarpOfTheirFrames) {
  // The ego turns and drives; cars move. The reference warps with LibTorch.
  std::vector<LabelFrame> frames(7);
  for (int t = 0; t < 7; ++t) {
    frames[t].ego_pose = EgoAt(3.1 * t + 0.2 * t * t, 0.7 * t * t, 0.13 * t);
    frames[t].boxes = {Car("a", 14 + 2.3 * t, 3 + 0.4 * t), Car("b", -9 + 1.1 * t, -6), Car("c", 25, 11 - 0.9 * t)};
  }
  for (WarpMode mode : {WarpMode::kFieryExact, WarpMode::kRigid}) {
    LabelOptions options;
    options.warp = mode;
    auto labels = BuildLabelTensors(frames, 2, options);
    ASSERT_TRUE(labels.ok()) << labels.status();
    const at::Tensor expected = testing::TorchWarpedInstances(frames, 2, options);
    for (int k = 1; k < 5; ++k) {
      ASSERT_GT(expected[k].gt(0).sum().item<int64_t>(), 0);
      EXPECT_TRUE(at::equal(labels->instance[k], expected[k]))
          << "frame " << k << ", rigid " << (mode == WarpMode::kRigid);
    }
  }
}

TEST(LabelBuilderTest, RejectsABadPresentIndex) {
  auto labels = BuildLabelTensors(Window(1, 1), 9, LabelOptions{});
  ASSERT_FALSE(labels.ok());
  EXPECT_NE(labels.status().message().find("present frame 9 outside a window of 7"), std::string::npos);
}

}  // namespace
}  // namespace tbp::labels
