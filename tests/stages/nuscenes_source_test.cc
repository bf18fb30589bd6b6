// NuScenesSourceNode over a tiny written nuScenes root (tests/nuscenes/fixture.h): which
// samples it emits, in which order, with which cameras, poses and window tokens.
#include <gtest/gtest.h>

#include <fstream>
#include <mutex>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/registry.h"
#include "proto/frame.pb.h"
#include "tests/nuscenes/fixture.h"

namespace tbp::testing {
namespace {

std::mutex refs_mutex;
std::vector<SampleRef> refs;

class SampleRefSink final : public Node {
 public:
  // Ordered, not just serial: the tests check the source's order, and a serial node gets its
  // inputs in whatever order the workers deliver them (a loaded machine swaps them).
  static NodeContract Contract() { return NodeContract().Input("SAMPLE", "tbp.SampleRef").Ordered(); }
  Status Process(ProcessContext& ctx) override {
    const SampleRef* ref = ctx.Input("SAMPLE").MessageAs<SampleRef>();
    TBP_RET_CHECK(ref != nullptr, "no SampleRef");
    TBP_RET_CHECK(ctx.meta().sample_token() == ref->sample_token(), "meta and message disagree");
    std::lock_guard<std::mutex> lock(refs_mutex);
    refs.push_back(*ref);
    return OkStatus();
  }
};
TBP_REGISTER_NODE(SampleRefSink);

RunResult RunSource(const std::string& root, const std::string& extra_options, const std::string& split) {
  refs.clear();
  auto config = ParseGraphText(R"pb(
    node { name: "dataset" node: "NuScenesSourceNode" output_stream: "SAMPLE:s"
      options { [type.googleapis.com/tbp.NuScenesSourceOptions] { version: "v1.0-mini" )pb" +
                                   extra_options + R"pb( } } }
    node { name: "sink" node: "SampleRefSink" input_stream: "SAMPLE:s" }
  )pb",
                               "g");
  EXPECT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  EXPECT_TRUE(graph.ok()) << graph.status();
  RunParams params;
  params.values["dataroot"] = root;
  params.values["split"] = split;
  return RunGraph(*graph, params);
}

class NuScenesSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fixture_ = nuscenes::testing::MakeFixture(/*samples_per_scene=*/8);
    root_ = nuscenes::testing::FreshDir();
    fixture_.Write(root_);
    // The fixture holds 2 of the 10 mini scenes; custom splits select them.
    std::ofstream(root_ + "/v1.0-mini/splits.json") << R"({"train": ["scene-0061"], "val": ["scene-0103"]})";
  }
  nuscenes::testing::Fixture fixture_;
  std::string root_;
};

TEST_F(NuScenesSourceTest, EmitsFullWindowSamplesInSceneOrderWithTheirWindow) {
  RunResult r = RunSource(root_, "", "train");  // scene-0061
  ASSERT_TRUE(r.status.ok()) << r.status;
  // 8 key frames, window 3 past (incl. present) + 4 future: positions 2 and 3.
  ASSERT_EQ(refs.size(), 2u);
  const auto& scene = fixture_.scene_samples[0];
  for (int k = 0; k < 2; ++k) {
    const SampleRef& ref = refs[k];
    EXPECT_EQ(ref.sample_token(), scene[2 + k]);
    EXPECT_EQ(ref.scene_name(), "scene-0061");
    EXPECT_EQ(ref.index_in_scene(), 2 + k);
    ASSERT_EQ(ref.camera_size(), 6);
    EXPECT_EQ(ref.camera(0).calibration().camera(), "CAM_FRONT");
    EXPECT_EQ(ref.camera(5).calibration().camera(), "CAM_FRONT_LEFT");
    EXPECT_EQ(ref.camera(0).calibration().intrinsic_size(), 9);
    EXPECT_EQ(ref.camera(0).calibration().image_width(), 1600);
    EXPECT_EQ(ref.camera(0).calibration().ego_to_global().rotation_size(), 4);
    EXPECT_NE(ref.camera(0).image_path().find("samples/CAM_FRONT/"), std::string::npos);
    // The BEV frame: LIDAR_TOP's ego pose, translation (5k, 2k, 0) in the fixture.
    EXPECT_DOUBLE_EQ(ref.lidar_ego_to_global().translation(0), 5.0 * (2 + k));
    EXPECT_DOUBLE_EQ(ref.lidar_ego_to_global().translation(1), 2.0 * (2 + k));
  }
  EXPECT_EQ(r.samples.size(), 2u);
  EXPECT_EQ(r.samples[0].scene_token, fixture_.scenes[0]);
}

TEST_F(NuScenesSourceTest, WithoutTheFullWindowRuleEverySampleIsEmittedWithACutWindow) {
  RunResult r = RunSource(root_, "require_full_window: false", "val");  // scene-0103
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(refs.size(), 8u);
  EXPECT_EQ(refs[0].index_in_scene(), 0) << "the first key frame, which has no past";
  EXPECT_EQ(refs[7].index_in_scene(), 7) << "the last, which has no future";
  for (int k = 0; k < 8; ++k) EXPECT_EQ(refs[k].sample_token(), fixture_.scene_samples[1][k]) << "next-chain order";
}

TEST_F(NuScenesSourceTest, UnknownSplitFailsToOpenNamingIt) {
  RunResult r = RunSource(root_, "", "no_such_split");
  ASSERT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message().find("node 'dataset' (NuScenesSourceNode) failed to open"), std::string::npos);
  EXPECT_NE(r.status.message().find("no_such_split"), std::string::npos) << r.status;
}

}  // namespace
}  // namespace tbp::testing
