// The generated world is what the rest of the project reads: our checker finds nothing
// wrong with it, the reader loads it, its splits select its scenes, and its labels carry
// signal (vehicles in the present frame and moving ones in the future), warped into the
// present frame as LibTorch's grid_sample warps them.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <unistd.h>

#include <filesystem>

#include "data/labels/dataset_labels.h"
#include "data/labels/label_tensors.h"
#include "data/nuscenes/checker.h"
#include "data/nuscenes/database.h"
#include "data/nuscenes/splits.h"
#include "data/nuscenes/windows.h"
#include "data/synthetic/generator.h"
#include "tests/labels/torch_warp_reference.h"

namespace tbp::synthetic {
namespace {

// Each test generates its own world (about a second) into a folder of its own process:
// ctest runs tests in parallel, and a failure here must fail the test, not skip it (which
// a fatal failure in SetUpTestSuite would do).
class GeneratedWorldTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ =
        (std::filesystem::path(::testing::TempDir()) / ("tbp_generated_world_" + std::to_string(::getpid()))).string();
    std::filesystem::remove_all(root_);
    GeneratorOptions o;
    o.out_dir = root_;
    o.num_scenes = 2;
    o.samples_per_scene = 10;
    o.image_width = 400;
    o.image_height = 225;
    o.seed = 3;
    auto summary = GenerateDataset(o);
    ASSERT_TRUE(summary.ok()) << summary.status();
  }
  void TearDown() override { std::filesystem::remove_all(root_); }
  std::string root_;
};

TEST_F(GeneratedWorldTest, OurCheckerFindsNoProblem) {
  const auto problems = nuscenes::CheckDataset(root_, "v1.0-mini");
  for (const auto& p : problems) ADD_FAILURE() << p.table << " " << p.token << " " << p.field << ": " << p.message;
  EXPECT_TRUE(problems.empty());
}

TEST_F(GeneratedWorldTest, ReaderSplitsAndLabelsWork) {
  auto db = nuscenes::Database::Load(root_, "v1.0-mini");
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ((*db)->scene_count(), 2u);
  EXPECT_EQ((*db)->sample_count(), 20u);
  auto splits = nuscenes::Splits::Load(root_, "v1.0-mini");
  ASSERT_TRUE(splits.ok()) << splits.status();
  auto train = nuscenes::SplitSceneRows(**db, *splits, "train");
  auto val = nuscenes::SplitSceneRows(**db, *splits, "val");
  ASSERT_TRUE(train.ok() && val.ok());
  EXPECT_EQ(train->size() + val->size(), 2u);
  EXPECT_GE(val->size(), 1u);

  std::vector<nuscenes::Row> all = *train;
  all.insert(all.end(), val->begin(), val->end());
  const auto windowed = nuscenes::SamplesWithFullWindow(**db, all);
  ASSERT_EQ(windowed.samples.size(), 8u) << "10 key frames per scene, window of 7";
  int64_t vehicle_pixels = 0, moving_pixels = 0;
  for (nuscenes::Row s : windowed.samples) {
    auto window = nuscenes::WindowOf(**db, s);
    ASSERT_TRUE(window.ok());
    const auto frames = labels::WindowFrames(**db, *window);
    auto labels = labels::BuildLabelTensors(frames, 2, labels::LabelOptions{});
    ASSERT_TRUE(labels.ok()) << labels.status();
    // The generated world's own ego motions: the torch-free warp agrees with LibTorch's.
    EXPECT_TRUE(at::equal(labels->instance, labels::testing::TorchWarpedInstances(frames, 2, labels::LabelOptions{})));
    vehicle_pixels += labels->segmentation[0].sum().item<int64_t>();
    const at::Tensor flow = labels->flow[0];
    moving_pixels += (flow.ne(255) & flow.abs().gt(0.5)).any(0).sum().item<int64_t>();
  }
  EXPECT_GT(vehicle_pixels, 200) << "vehicles are labelled in the present frames";
  EXPECT_GT(moving_pixels, 20) << "some labelled vehicles move";
  labels::MapCache maps(root_);
  auto map = maps.ForSample(**db, windowed.samples[0]);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_FALSE((*map)->drivable_area.empty());
  EXPECT_FALSE((*map)->lane.empty());
}

}  // namespace
}  // namespace tbp::synthetic
