// The libraries that build without LibTorch, used without it: .npy files (tbp_util), graph
// configs (tbp_config), the metrics on plain memory (tbp_metrics) and the labels as arrays
// (tbp_labels). This binary links none of LibTorch (torch_free_link_test.sh checks), so a
// sanitizer or fuzz build of these parts needs none either.
#include <gtest/gtest.h>

#include <fstream>
#include <vector>

#include "core/graph_config.h"
#include "core/npy.h"
#include "core/registry.h"
#include "data/labels/label_builder.h"
#include "eval/metrics/bev_metrics.h"
#include "geometry/rigid.h"
#include "proto/model_options.pb.h"

namespace tbp {
namespace {

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

// --- .npy ---------------------------------------------------------------------------------

std::string WriteRaw(const std::string& name, const std::string& header_dict, const std::string& data) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::string header = header_dict;
  header.append((64 - (10 + header.size() + 1) % 64) % 64, ' ');
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(header.size() & 0xff), static_cast<char>(header.size() >> 8)};
  out.write(len, 2);
  out << header << data;
  return path;
}

TEST(TorchFreeNpyTest, ArraysRoundTrip) {
  const std::string path = ::testing::TempDir() + "/plain.npy";
  const std::vector<int32_t> values = {1, -2, 3, 4, 5, 6};
  NpyHeader header;
  header.dtype = NpyDtype::kInt32;
  header.shape = {2, 3};
  ASSERT_TRUE(WriteNpyArray(path, header, values.data()).ok());
  auto back = ReadNpyArray(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->header.shape, header.shape);
  EXPECT_EQ(back->header.dtype, NpyDtype::kInt32);
  ASSERT_EQ(back->bytes.size(), 24u);
  EXPECT_EQ(reinterpret_cast<const int32_t*>(back->bytes.data())[1], -2);
}

TEST(TorchFreeNpyTest, HostileHeadersAreRefusedBeforeAnyAllocation) {
  const std::string eight_floats(32, '\0');
  struct Case {
    const char* shape;
    const char* message;
  };
  for (const Case& c : {Case{"(5, 100000000, 100000)", "truncated data (shape (5, 100000000, 100000) of float32"},
                        Case{"(5, abc, 200)", "dimension 'abc' that is not a non-negative integer"},
                        Case{"(-5, 200, 200)", "dimension '-5' that is not a non-negative integer"},
                        Case{"(99999999999999999999,)", "not a non-negative integer"},
                        Case{"(4294967296, 4294967296, 4294967296)", "truncated data"}}) {
    const std::string path =
        WriteRaw("hostile.npy", std::string("{'descr': '<f4', 'fortran_order': False, 'shape': ") + c.shape + ", }",
                 eight_floats);
    auto r = ReadNpyArray(path);
    ASSERT_FALSE(r.ok()) << c.shape;
    EXPECT_EQ(r.status().code(), StatusCode::kDataLoss) << c.shape;
    EXPECT_CONTAINS(r.status().message(), "hostile.npy");
    EXPECT_CONTAINS(r.status().message(), c.message);
  }
  // What fits is read: (2, 4) float32 is exactly the 32 bytes.
  auto fits =
      ReadNpyArray(WriteRaw("fits.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 4), }", eight_floats));
  EXPECT_TRUE(fits.ok()) << fits.status();
  auto empty = ReadNpyArray(
      WriteRaw("empty.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000000, 0), }", ""));
  EXPECT_TRUE(empty.ok()) << empty.status();
  // Found by the .npy fuzzer: zero elements, but huge other dimensions whose product
  // overflowed before the zero was reached.
  auto huge_but_empty = ReadNpyArray(WriteRaw(
      "huge_empty.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (770000000000000000, 10000000, 0), }", ""));
  ASSERT_TRUE(huge_but_empty.ok()) << huge_but_empty.status();
  EXPECT_EQ(huge_but_empty->header.NumElements(), 0);
  EXPECT_TRUE(huge_but_empty->bytes.empty());
  auto big_endian =
      ReadNpyArray(WriteRaw("be.npy", "{'descr': '>f4', 'fortran_order': False, 'shape': (2, 4), }", eight_floats));
  EXPECT_EQ(big_endian.status().code(), StatusCode::kUnimplemented);
  auto dir = ReadNpyArray(::testing::TempDir());
  EXPECT_CONTAINS(dir.status().message(), "is a directory");
}

// --- graph configs --------------------------------------------------------------------------

class TorchFreeConfigTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // A node type known by its contract alone: config loading needs no factory.
    NodeTypeInfo info;
    info.name = "PlainGridNode";
    info.contract = [] { return NodeContract("a grid").Options<BevGridOptions>(); };
    info.origin = "built-in";
    ASSERT_TRUE(NodeRegistry::Global().Register(std::move(info)).ok());
  }
};

constexpr const char* kBase = R"pb(
  name: "plain"
  executor { num_threads: 2 }
  node { name: "grid" node: "PlainGridNode"
    options { [type.googleapis.com/tbp.BevGridOptions] { x_min: -40 x_max: 40 } } }
)pb";

TEST_F(TorchFreeConfigTest, ParsesMergesOverlaysAndAppliesSets) {
  auto config = ParseGraphText(kBase, "base.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  auto overlay = ParseGraphText(R"pb(
    node { name: "grid" options { [type.googleapis.com/tbp.BevGridOptions] { resolution: 0.25 } } }
  )pb",
                                "overlay.pbtxt");
  ASSERT_TRUE(overlay.ok()) << overlay.status();
  ASSERT_TRUE(MergeOverlay(&*config, *overlay).ok());
  ASSERT_TRUE(ApplySet(&*config, "grid.x_max=30").ok());
  ASSERT_TRUE(ApplySet(&*config, "executor.max_in_flight=3").ok());
  auto options = UnpackNodeOptions(config->node(0));
  ASSERT_TRUE(options.ok()) << options.status();
  const auto& grid = static_cast<const BevGridOptions&>(**options);
  EXPECT_EQ(grid.x_min(), -40);
  EXPECT_EQ(grid.x_max(), 30);
  EXPECT_EQ(grid.resolution(), 0.25);
  EXPECT_EQ(config->executor().num_threads(), 2);
  EXPECT_EQ(config->executor().max_in_flight(), 3);
}

TEST_F(TorchFreeConfigTest, ErrorsNameTheFileLineNodeAndField) {
  auto bad = ParseGraphText(
      R"pb(node { name: "grid" node: "PlainGridNode"
                  options { [type.googleapis.com/tbp.BevGridOptions] { x_mni: 1 } } })pb",
      "bad.pbtxt");
  ASSERT_FALSE(bad.ok());
  EXPECT_CONTAINS(bad.status().message(), "bad.pbtxt:2:");
  EXPECT_CONTAINS(bad.status().message(), "node 'grid'");
  EXPECT_CONTAINS(bad.status().message(), "x_mni");
  auto config = ParseGraphText(kBase, "base.pbtxt");
  ASSERT_TRUE(config.ok());
  EXPECT_CONTAINS(ApplySet(&*config, "grid.nope=1").message(), "nope");
  EXPECT_CONTAINS(ApplySet(&*config, "gird.x_min=1").message(), "no node named 'gird'");
}

// --- metrics --------------------------------------------------------------------------------

TEST(TorchFreeMetricsTest, HalfOverlapIsNoMatchAndTheCropIsAView) {
  // TC3 of docs/evaluation.md on plain memory: a 2-cell GT and a 2-cell prediction sharing
  // one cell have IoU 1/3: no match (FP 1, FN 1); IoU counts 1 TP, 1 FP, 1 FN.
  std::vector<int32_t> gt = {1, 1, 0, 0}, pred = {0, 1, 1, 0};
  const auto g = eval::IdMaps::Dense(gt.data(), 1, 1, 4), p = eval::IdMaps::Dense(pred.data(), 1, 1, 4);
  auto counts = eval::ScoreSample(p, p, g, g, eval::MetricOptions{});
  ASSERT_TRUE(counts.ok()) << counts.status();
  EXPECT_EQ(counts->long_range.pq_tp, 0);
  EXPECT_EQ(counts->long_range.pq_fp, 1);
  EXPECT_EQ(counts->long_range.pq_fn, 1);
  EXPECT_EQ(counts->long_range.iou_tp, 1);
  EXPECT_EQ(counts->long_range.iou_fp, 1);
  EXPECT_EQ(counts->long_range.iou_fn, 1);
  // 8 x 8 cells of 5 m: the 30 m short range is the central 6 x 6; a vehicle on the
  // border ring counts only at long range.
  std::vector<int32_t> ring(64, 0);
  ring[0] = 1;
  ring[3 * 8 + 3] = 2;
  eval::MetricOptions coarse;
  coarse.resolution = 5;
  const auto r = eval::IdMaps::Dense(ring.data(), 1, 8, 8);
  auto perfect = eval::ScoreSample(r, r, r, r, coarse);
  ASSERT_TRUE(perfect.ok());
  EXPECT_EQ(perfect->long_range.pq_tp, 2);
  EXPECT_EQ(perfect->short_range.pq_tp, 1);
  std::vector<int32_t> other(2 * 64, 0);
  auto mismatched = eval::ScoreSample(eval::IdMaps::Dense(other.data(), 2, 8, 8), r, r, r, coarse);
  ASSERT_FALSE(mismatched.ok());
  EXPECT_CONTAINS(mismatched.status().message(), "pred instance has shape [2, 8, 8], expected [1, 8, 8]");
}

// --- labels ---------------------------------------------------------------------------------

TEST(TorchFreeLabelsTest, AParkedCarStaysPutInThePresentFrame) {
  std::vector<labels::LabelFrame> frames(7);
  for (int t = 0; t < 7; ++t) {
    frames[t].ego_pose = geometry::PoseMatrix({2.0 * t, 0, 0}, Eigen::Quaterniond::Identity());
    labels::LabelBox car;
    car.instance_token = "parked";
    car.category = "vehicle.car";
    car.center = {15, -8, 0.8};
    car.wlh = {2, 4, 1.6};
    frames[t].boxes = {car};
  }
  auto l = labels::BuildLabels(frames, 2, labels::LabelOptions{});
  ASSERT_TRUE(l.ok()) << l.status();
  ASSERT_EQ(l->instance.shape, (std::vector<int64_t>{5, 200, 200}));
  const size_t plane = 200 * 200;
  const std::vector<int32_t> present(l->instance.values.begin(), l->instance.values.begin() + plane);
  int64_t cells = 0;
  for (int32_t id : present) cells += id == 1;
  EXPECT_GT(cells, 20);
  for (int k = 1; k < 5; ++k) {
    const std::vector<int32_t> future(l->instance.values.begin() + k * plane,
                                      l->instance.values.begin() + (k + 1) * plane);
    EXPECT_EQ(future, present) << "future frame " << k;
  }
}

}  // namespace
}  // namespace tbp
