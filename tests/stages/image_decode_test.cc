// Image preparation (FIERY's resize and crop, intrinsics, normalisation, bad files) and
// ImageDecodeNode in a graph over a generated world.
#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <opencv2/imgcodecs.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <mutex>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/registry.h"
#include "data/images/image_ops.h"
#include "data/synthetic/generator.h"

namespace tbp::stages {
namespace {

TEST(ImageOpsTest, FieryResizeAndCropOfA1600x900Image) {
  auto plan = images::PlanResizeCrop(1600, 900, 480, 224);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_DOUBLE_EQ(plan->scale, 0.3);
  EXPECT_EQ(plan->resized_height, 270);
  EXPECT_EQ(plan->crop_top, 46);
  EXPECT_EQ(plan->crop_left, 0);
  const std::array<double, 9> k = {1266.4, 0, 816.3, 0, 1266.4, 491.5, 0, 0, 1};
  const auto adj = images::AdjustIntrinsics(k, *plan);
  EXPECT_NEAR(adj[0], 379.92, 1e-9);
  EXPECT_NEAR(adj[4], 379.92, 1e-9);
  EXPECT_NEAR(adj[2], 244.89, 1e-9);
  EXPECT_NEAR(adj[5], 0.3 * 491.5 - 46, 1e-9);
  EXPECT_EQ(adj[8], 1);
}

TEST(ImageOpsTest, AdjustedIntrinsicsProjectToTheResizedCroppedPixel) {
  auto plan = images::PlanResizeCrop(1600, 900, 480, 224);
  ASSERT_TRUE(plan.ok());
  const std::array<double, 9> k = {1200, 0, 800, 0, 1100, 450, 0, 0, 1};
  const auto adj = images::AdjustIntrinsics(k, *plan);
  const double x = 2.5, y = -1.0, z = 12.0;  // a point in the camera frame
  const double u = (k[0] * x + k[2] * z) / z, v = (k[4] * y + k[5] * z) / z;
  const double u2 = (adj[0] * x + adj[2] * z) / z, v2 = (adj[4] * y + adj[5] * z) / z;
  EXPECT_NEAR(u2, u * 0.3, 1e-9);
  EXPECT_NEAR(v2, v * 0.3 - 46, 1e-9);
}

// An image file smaller than the resolution its intrinsics were calibrated at (a downscaled copy
// of nuScenes, 800 x 450 for 1600 x 900): the intrinsics' first two rows scale with the file
// (fx, skew, cx and fy, cy alike) before the resize and crop, so a point still projects onto the
// pixel it shows.
TEST(ImageOpsTest, IntrinsicsFollowTheFilesOwnSize) {
  auto plan = images::PlanResizeCrop(800, 450, 480, 224);
  ASSERT_TRUE(plan.ok());
  const std::array<double, 9> k = {1200, 0, 800, 0, 1100, 450, 0, 0, 1};  // calibrated at 1600 wide
  const auto prepared = images::PreparedIntrinsics(k, /*calibrated_width=*/1600, /*file_width=*/800, *plan);
  const double x = 2.5, y = -1.0, z = 12.0;
  const double u = (k[0] * x + k[2] * z) / z, v = (k[4] * y + k[5] * z) / z;  // pixel at 1600 x 900
  EXPECT_NEAR((prepared[0] * x + prepared[2] * z) / z, u * 0.5 * plan->scale - plan->crop_left, 1e-9);
  EXPECT_NEAR((prepared[4] * y + prepared[5] * z) / z, v * 0.5 * plan->scale - plan->crop_top, 1e-9);
  // A file of the calibrated size: the intrinsics are the resize-and-crop's alone.
  EXPECT_EQ(images::PreparedIntrinsics(k, 1600, 1600, *plan), images::AdjustIntrinsics(k, *plan));
}

TEST(ImageOpsTest, TooSmallImageIsAnError) {
  auto plan = images::PlanResizeCrop(1600, 900, 480, 300);
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("270 rows high, fewer than the 300"), std::string::npos);
}

TEST(ImageOpsTest, PrepareImageNormalisesRgb) {
  cv::Mat bgr(90, 160, CV_8UC3, cv::Scalar(0, 128, 255));  // B, G, R
  auto plan = images::PlanResizeCrop(160, 90, 48, 22);
  ASSERT_TRUE(plan.ok());
  at::Tensor t = images::PrepareImage(bgr, *plan, images::kImageNetMean, images::kImageNetStd);
  EXPECT_EQ(t.sizes(), (std::vector<int64_t>{3, 22, 48}));
  EXPECT_NEAR(t[0][5][5].item<float>(), (1.0f - 0.485f) / 0.229f, 1e-5) << "channel 0 is red";
  EXPECT_NEAR(t[1][5][5].item<float>(), (128 / 255.0f - 0.456f) / 0.224f, 1e-5);
  EXPECT_NEAR(t[2][5][5].item<float>(), (0.0f - 0.406f) / 0.225f, 1e-5);
}

TEST(ImageOpsTest, MissingTruncatedAndGarbageFilesNameThePath) {
  const std::string dir = ::testing::TempDir();
  auto missing = images::ReadCameraImage(dir + "/nope.jpg");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("nope.jpg"), std::string::npos);

  cv::Mat img(40, 60, CV_8UC3, cv::Scalar(10, 20, 30));
  std::vector<uchar> bytes;
  cv::imencode(".jpg", img, bytes);
  std::ofstream(dir + "/cut.jpg", std::ios::binary).write(reinterpret_cast<char*>(bytes.data()), bytes.size() / 2);
  auto cut = images::ReadCameraImage(dir + "/cut.jpg");
  EXPECT_EQ(cut.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(cut.status().message().find("cut.jpg is truncated"), std::string::npos);

  std::ofstream(dir + "/junk.jpg") << "not an image";
  auto junk = images::ReadCameraImage(dir + "/junk.jpg");
  EXPECT_EQ(junk.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(junk.status().message().find("junk.jpg cannot be decoded"), std::string::npos);

  std::ofstream(dir + "/whole.jpg", std::ios::binary).write(reinterpret_cast<char*>(bytes.data()), bytes.size());
  auto whole = images::ReadCameraImage(dir + "/whole.jpg");
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_EQ(whole->cols, 60);
}

std::mutex packets_mutex;
std::vector<PacketPtr> packets;

class CollectSink final : public Node {
 public:
  static NodeContract Contract() { return NodeContract().Input("IN", kTensorsType).Serial(); }
  Status Process(ProcessContext& ctx) override {
    std::lock_guard<std::mutex> lock(packets_mutex);
    packets.push_back(ctx.InputPtr("IN"));
    return OkStatus();
  }
};
TBP_REGISTER_NODE(CollectSink);

TEST(ImageDecodeNodeTest, DecodesEveryCameraOfAGeneratedWorldAndRecordsBadImages) {
  const std::string root = ::testing::TempDir() + "/tbp_decode_world_" + std::to_string(::getpid());
  std::filesystem::remove_all(root);
  synthetic::GeneratorOptions o;
  o.out_dir = root;
  o.num_scenes = 1;
  o.samples_per_scene = 3;
  o.image_width = 320;
  o.image_height = 180;
  o.seed = 4;
  ASSERT_TRUE(synthetic::GenerateDataset(o).ok());
  auto config = ParseGraphText(R"pb(
    node { name: "dataset" node: "NuScenesSourceNode" output_stream: "SAMPLE:s"
      options { [type.googleapis.com/tbp.NuScenesSourceOptions] { version: "v1.0-mini" split: "train" require_full_window: false } } }
    node { name: "decode" node: "ImageDecodeNode" input_stream: "SAMPLE:s" output_stream: "IMAGES:cams"
      options { [type.googleapis.com/tbp.ImageDecodeOptions] { height: 64 width: 128 } } }
    node { name: "gather" node: "GatherNode" input_stream: "PARTS:cams" output_stream: "TENSORS:all" }
    node { name: "sink" node: "CollectSink" input_stream: "IN:all" }
  )pb",
                               "g");
  ASSERT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  ASSERT_TRUE(graph.ok()) << graph.status();
  RunParams params;
  params.values["dataroot"] = root;
  packets.clear();
  RunResult r = RunGraph(*graph, params);
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.samples.size(), 3u);
  ASSERT_EQ(packets.size(), 3u);
  for (const PacketPtr& p : packets) {
    auto image = p->Get("image");
    ASSERT_TRUE(image.ok());
    EXPECT_EQ(image->sizes(), (std::vector<int64_t>{6, 3, 64, 128}));
    auto k = p->Get("intrinsics");
    ASSERT_TRUE(k.ok());
    EXPECT_EQ(k->sizes(), (std::vector<int64_t>{6, 3, 3}));
    auto e = p->Get("sensor_to_ego");
    ASSERT_TRUE(e.ok());
    EXPECT_NEAR((*e)[0][3][3].item<float>(), 1.0f, 1e-6);
    // Rotation blocks are orthonormal.
    at::Tensor rot = e->slice(1, 0, 3).slice(2, 0, 3);
    EXPECT_TRUE(at::allclose(at::matmul(rot, rot.transpose(1, 2)), at::eye(3).expand({6, 3, 3}), 1e-5, 1e-5));
  }

  // Remove one CAM_BACK image: exactly one sample fails, naming the file.
  std::string victim;
  for (const auto& f : std::filesystem::directory_iterator(root + "/samples/CAM_BACK")) victim = f.path().string();
  std::filesystem::remove(victim);
  packets.clear();
  r = RunGraph(*graph, params);
  ASSERT_TRUE(r.status.ok()) << r.status;
  EXPECT_EQ(r.failed_count(), 1);
  EXPECT_EQ(packets.size(), 2u);
  for (const auto& s : r.samples) {
    if (s.done) continue;
    EXPECT_EQ(s.failed_node, "decode");
    EXPECT_NE(s.reason.find(std::filesystem::path(victim).filename().string()), std::string::npos) << s.reason;
  }
}

}  // namespace
}  // namespace tbp::stages
