// TemporalBufferNode: POSESYNC through the real runtime (parts, order, poses, shared
// tensors, resets and gaps) and WARP against hand-worked cell positions.
#include "stages/temporal_buffer/temporal_buffer_node.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/registry.h"
#include "proto/frame.pb.h"
#include "stages/demo/demo_registration.h"
#include "stages/stages.h"
#include "tests/lib/checked_process.h"

namespace tbp::stages {
namespace {

// --- the test stream -------------------------------------------------------------------

// Frame k of the stream: scene A has 5 frames, scene B 4. Poses have pitch and roll so that
// the yaw-only reduction matters.
constexpr int kFramesA = 5;
constexpr int kFrames = 9;
constexpr int kCameras = 2;

std::string SceneOf(int k) { return k < kFramesA ? "scene-A" : "scene-B"; }
int IndexOf(int k) { return k < kFramesA ? k : k - kFramesA; }
double YawOf(int k) { return 0.3 * k - 1.0; }
Eigen::Vector3d TranslationOf(int k) { return {100.0 + 2.0 * k, -50.0 + 0.5 * k * k, 1.5 + 0.1 * k}; }
Eigen::Quaterniond RotationOf(int k) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(YawOf(k), Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(0.05 + 0.01 * k, Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(-0.03 * k, Eigen::Vector3d::UnitX()));
}

// Hand-built yaw-only BEV pose of frame k (rotation about z by the yaw, full translation).
Eigen::Matrix4d ExpectedBevPose(int k) {
  const double c = std::cos(YawOf(k)), s = std::sin(YawOf(k));
  const Eigen::Vector3d t = TranslationOf(k);
  Eigen::Matrix4d m;
  m << c, -s, 0, t.x(), s, c, 0, t.y(), 0, 0, 1, t.z(), 0, 0, 0, 1;
  return m;
}

void SetPose(RigidTransform* t, const Eigen::Vector3d& translation, const Eigen::Quaterniond& q) {
  t->clear_translation();
  t->clear_rotation();
  for (int i = 0; i < 3; ++i) t->add_translation(translation[i]);
  t->add_rotation(q.w());
  t->add_rotation(q.x());
  t->add_rotation(q.y());
  t->add_rotation(q.z());
}

std::shared_ptr<SampleRef> MakeRef(int k, const std::string& scene, int index, const Eigen::Vector3d& t,
                                   const Eigen::Quaterniond& q) {
  auto ref = std::make_shared<SampleRef>();
  ref->set_sample_token("sample-" + std::to_string(k));
  ref->set_scene_token(scene);
  ref->set_index_in_scene(index);
  SetPose(ref->mutable_lidar_ego_to_global(), t, q);
  return ref;
}

// Data pointers of the tensors the source made, by frame, to check nothing is copied.
struct SourceLog {
  std::mutex mutex;
  std::map<int, const void*> feat0_data;
};
SourceLog& Log() {
  static SourceLog log;
  return log;
}

// Emits the camera packet of frames 0..kFrames-1: feat0 [N, 2, 2, 3] and feat1 [N, 2, 1, 2]
// filled with k and 10k, and calibration tensors tagged with k.
class BufferTestSource final : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test source: camera packets with SampleRefs").Output("OUT", kTensorsType).Serial();
  }
  Status Process(ProcessContext& ctx) override {
    if (next_ >= kFrames) return StopStatus();
    const int k = next_++;
    PacketMeta& meta = ctx.mutable_meta();
    meta.set_scene_token(SceneOf(k));
    meta.set_sample_token("sample-" + std::to_string(k));
    meta.set_index_in_scene(IndexOf(k));
    Packet p = ctx.NewPacket();
    p.message = MakeRef(k, SceneOf(k), IndexOf(k), TranslationOf(k), RotationOf(k));
    at::Tensor feat0 = at::full({kCameras, 2, 2, 3}, static_cast<float>(k));
    {
      std::lock_guard<std::mutex> lock(Log().mutex);
      Log().feat0_data[k] = feat0.data_ptr();
    }
    p.Add("feat0", feat0, "NCHW");
    p.Add("feat1", at::full({kCameras, 2, 1, 2}, 10.0f * k), "NCHW");
    p.Add("intrinsics", at::eye(3).expand({kCameras, 3, 3}) * (k + 1));
    p.Add("sensor_to_ego", at::eye(4).expand({kCameras, 4, 4}).contiguous() + k);
    p.Add("ego_to_global", at::eye(4).expand({kCameras, 4, 4}).contiguous() - k);
    return ctx.Emit("OUT", std::move(p));
  }

 private:
  int next_ = 0;
};
TBP_REGISTER_NODE(BufferTestSource);

// Keeps every packet it receives.
std::mutex g_sink_mutex;
std::vector<PacketPtr> g_sink;
class BufferCaptureSink final : public Node {
 public:
  static NodeContract Contract() { return NodeContract("test sink: keeps packets").Input("IN", kTensorsType).Serial(); }
  Status Process(ProcessContext& ctx) override {
    std::lock_guard<std::mutex> lock(g_sink_mutex);
    g_sink.push_back(ctx.InputPtr("IN"));
    return OkStatus();
  }
};
TBP_REGISTER_NODE(BufferCaptureSink);

RunResult RunText(const std::string& text) {
  {
    std::lock_guard<std::mutex> lock(g_sink_mutex);
    g_sink.clear();
  }
  auto config = ParseGraphText(text, "buffer_test.pbtxt");
  EXPECT_TRUE(config.ok()) << config.status();
  if (!config.ok()) return {};
  auto graph = BuildGraph(*config);
  EXPECT_TRUE(graph.ok()) << graph.status();
  if (!graph.ok()) return {};
  return RunGraph(*graph, RunParams{});
}

// source -> random delays (reorders; optionally fails one sample) -> buffer -> [gather] -> sink
std::string PoseSyncGraph(int fail_on_sequence, bool gather) {
  const Status demo_nodes = RegisterDemoNodesOnce("libtbp_demo_nodes (linked)");  // FaultInjectNode
  EXPECT_TRUE(demo_nodes.ok()) << demo_nodes;
  std::string g = StrCat() << R"pb(
    executor { max_in_flight: 4 num_threads: 4 }
    node { name: "source" node: "BufferTestSource" output_stream: "OUT:frames" }
    node { name: "delay" node: "FaultInjectNode" input_stream: "IN:frames" output_stream: "OUT:late"
      options { [type.googleapis.com/tbp.FaultInjectOptions] { max_delay_us: 2000 seed: 5 )pb"
                           << "fail_on_sequence: " << fail_on_sequence << R"pb( } } }
    node { name: "history" node: "TemporalBufferNode" input_stream: "FRAME:late" output_stream: "WINDOW:window"
      options { [type.googleapis.com/tbp.TemporalBufferOptions] { mode: POSESYNC frames: 3 } } }
  )pb";
  if (gather) {
    g += R"pb(
    node { name: "gather" node: "GatherNode" input_stream: "PARTS:window" output_stream: "TENSORS:stacked" }
    node { name: "sink" node: "BufferCaptureSink" input_stream: "IN:stacked" })pb";
  } else {
    g += R"pb(node { name: "sink" node: "BufferCaptureSink" input_stream: "IN:window" })pb";
  }
  return g;
}

// The window of sample k by the documented rule, from the list: frames k-2..k clamped to
// the first frame of k's run (same scene, consecutive, not failed).
struct Slot {
  int frame;
  bool valid;
};
std::vector<Slot> ExpectedWindow(int k, int failed) {
  int first = k;
  while (first > 0 && first - 1 != failed && SceneOf(first - 1) == SceneOf(k)) --first;
  std::vector<Slot> w;
  for (int j = k - 2; j <= k; ++j) w.push_back({std::max(first, j), j >= first});
  return w;
}

float Scalar(const Packet& p, const std::string& name) {
  const NamedTensor* t = p.Find(name);
  EXPECT_NE(t, nullptr) << name;
  return t ? t->tensor.to(at::kFloat).flatten()[0].item<float>() : NAN;
}

void CheckPoseSyncRun(int failed) {
  RunResult r = RunText(PoseSyncGraph(failed, /*gather=*/false));
  ASSERT_TRUE(r.status.ok()) << r.status;
  std::map<int64_t, std::map<int, PacketPtr>> parts;  // sequence -> part -> packet
  for (const PacketPtr& p : g_sink) {
    EXPECT_EQ(p->meta.num_parts(), 3);
    EXPECT_TRUE(parts[p->meta.sequence()].emplace(p->meta.part(), p).second) << "duplicate part";
  }
  ASSERT_EQ(parts.size(), static_cast<size_t>(failed >= 0 ? kFrames - 1 : kFrames));
  for (int k = 0; k < kFrames; ++k) {
    SCOPED_TRACE(::testing::Message() << "sample " << k);
    if (k == failed) {
      EXPECT_EQ(parts.count(k), 0u);
      EXPECT_FALSE(r.samples[k].done);
      continue;
    }
    ASSERT_EQ(parts[k].size(), 3u);
    const std::vector<Slot> want = ExpectedWindow(k, failed);
    for (int s = 0; s < 3; ++s) {
      SCOPED_TRACE(::testing::Message() << "slot " << s);
      const Packet& p = *parts[k].at(s);
      const int f = want[s].frame;
      // The frame's own tensors, shared with what the source made.
      EXPECT_EQ(Scalar(p, "feat0"), static_cast<float>(f));
      EXPECT_EQ(Scalar(p, "feat1"), 10.0f * f);
      EXPECT_EQ(Scalar(p, "intrinsics"), static_cast<float>(f + 1));
      EXPECT_EQ(Scalar(p, "sensor_to_ego"), static_cast<float>(1 + f));
      EXPECT_EQ(Scalar(p, "ego_to_global"), static_cast<float>(1 - f));
      ASSERT_NE(p.Find("feat0"), nullptr);
      EXPECT_EQ(p.Find("feat0")->tensor.data_ptr(), Log().feat0_data.at(f)) << "feat0 was copied";
      EXPECT_EQ(p.Find("feat0")->spec.frame_index(), s);
      // What the buffer adds.
      EXPECT_EQ(Scalar(p, "frame_valid"), want[s].valid ? 1.0f : 0.0f);
      EXPECT_EQ(p.Find("frame_valid")->tensor.dim(), 0);
      EXPECT_EQ(Scalar(p, "frame_offset"), static_cast<float>(s - 2));
      EXPECT_EQ(p.Find("frame_offset")->tensor.scalar_type(), at::kLong);
      const NamedTensor* g = p.Find("bev_to_global");
      ASSERT_NE(g, nullptr);
      ASSERT_EQ(g->tensor.scalar_type(), at::kDouble);
      ASSERT_EQ(g->tensor.sizes(), at::IntArrayRef({4, 4}));
      const Eigen::Matrix4d want_g = ExpectedBevPose(k);  // the PRESENT's, in every slot
      for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) EXPECT_NEAR(g->tensor[i][j].item<double>(), want_g(i, j), 1e-9);
      }
      // Meta and message are the present's.
      EXPECT_EQ(p.meta.sample_token(), "sample-" + std::to_string(k));
      ASSERT_NE(p.MessageAs<SampleRef>(), nullptr);
      EXPECT_EQ(p.MessageAs<SampleRef>()->sample_token(), "sample-" + std::to_string(k));
      // Never a frame of another scene.
      EXPECT_EQ(SceneOf(f), SceneOf(k));
    }
  }
}

TEST(TemporalBufferNodeTest, PoseSyncWindowsThroughTheRuntime) {
  LinkBuiltinStages();
  CheckPoseSyncRun(/*failed=*/-1);
}

TEST(TemporalBufferNodeTest, PoseSyncRestartsAfterAFailedSample) {
  // Sample 2 (scene A, index 2) fails upstream: 3 and 4 must not see 0 and 1.
  CheckPoseSyncRun(/*failed=*/2);
}

TEST(TemporalBufferNodeTest, GatherStacksTheWindowAlongAxisZero) {
  RunResult r = RunText(PoseSyncGraph(-1, /*gather=*/true));
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(g_sink.size(), static_cast<size_t>(kFrames));
  for (const PacketPtr& p : g_sink) {
    const int k = static_cast<int>(p->meta.sequence());
    SCOPED_TRACE(::testing::Message() << "sample " << k);
    at::Tensor feat0 = p->Find("feat0")->tensor;
    ASSERT_EQ(feat0.sizes(), at::IntArrayRef({3, kCameras, 2, 2, 3}));
    const auto want = ExpectedWindow(k, -1);
    at::Tensor valid = p->Find("frame_valid")->tensor;
    ASSERT_EQ(valid.sizes(), at::IntArrayRef({3}));
    for (int s = 0; s < 3; ++s) {
      EXPECT_EQ(feat0[s][0][0][0][0].item<float>(), static_cast<float>(want[s].frame));
      EXPECT_EQ(valid[s].item<int>(), want[s].valid ? 1 : 0);
    }
    EXPECT_EQ(p->Find("bev_to_global")->tensor.sizes(), at::IntArrayRef({3, 4, 4}));
    ASSERT_NE(p->MessageAs<SampleRef>(), nullptr);
    EXPECT_EQ(p->MessageAs<SampleRef>()->sample_token(), "sample-" + std::to_string(k));
  }
}

// --- direct calls (no runtime) ------------------------------------------------------------

class DirectBuffer {
 public:
  explicit DirectBuffer(const TemporalBufferOptions& options)
      : contract_(TemporalBufferNode::Contract()), options_(options) {}
  Status Open() {
    OpenContext ctx(name_, &options_, &params_);
    return node_.Open(ctx);
  }
  StatusOr<std::vector<PacketPtr>> Process(PacketPtr in) {
    ProcessContext ctx(&name_, &contract_, std::vector<PacketPtr>{in}, in->meta);
    TBP_RETURN_IF_ERROR(tbp::testing::CheckedProcess(node_, ctx, contract_, &options_));
    return ctx.emitted()[0];
  }
  TemporalBufferNode& node() { return node_; }

 private:
  std::string name_ = "history";
  NodeContract contract_;
  TemporalBufferOptions options_;
  RunParams params_;
  TemporalBufferNode node_;
};

TEST(TemporalBufferNodeTest, FailsClearlyWithoutSampleRef) {
  DirectBuffer b(TemporalBufferOptions{});
  ASSERT_TRUE(b.Open().ok());
  auto p = std::make_shared<Packet>();
  p->Add("feat0", at::zeros({1}));
  auto out = b.Process(p);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("SampleRef"), std::string::npos) << out.status();
}

TEST(TemporalBufferNodeTest, ResetClearsTheWindow) {
  DirectBuffer b(TemporalBufferOptions{});
  ASSERT_TRUE(b.Open().ok());
  auto frame = [](int k, int index) {
    auto p = std::make_shared<Packet>();
    p->message = MakeRef(k, "A", index, TranslationOf(k), RotationOf(k));
    p->Add("feat0", at::full({1}, static_cast<float>(k)));
    return p;
  };
  ASSERT_TRUE(b.Process(frame(0, 0)).ok());
  ASSERT_TRUE(b.node().Reset().ok());
  auto out = b.Process(frame(1, 1));  // adjacent, but the window was reset
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), 3u);
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ(Scalar(*(*out)[s], "feat0"), 1.0f);
    EXPECT_EQ(Scalar(*(*out)[s], "frame_valid"), s == 2 ? 1.0f : 0.0f);
  }
}

// WARP: an 8 x 8 grid of 1 m cells over [-4, 4]^2. Cell (row i, col j) has its centre at
// x = -3.5 + i, y = -3.5 + j.
TemporalBufferOptions WarpOptions(int frames, TemporalBufferOptions::Sampling sampling) {
  TemporalBufferOptions o;
  o.set_mode(TemporalBufferOptions::WARP);
  o.set_frames(frames);
  o.set_sampling(sampling);
  BevGridOptions* g = o.mutable_grid();
  g->set_x_min(-4);
  g->set_x_max(4);
  g->set_y_min(-4);
  g->set_y_max(4);
  g->set_resolution(1);
  return o;
}

// A yaw-only global pose (x, y, yaw), composed by hand.
Eigen::Matrix4d Planar(double x, double y, double yaw) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m(0, 3) = x;
  m(1, 3) = y;
  return m;
}

PacketPtr BevFrame(int k, const Eigen::Matrix4d& pose, at::Tensor bev) {
  auto p = std::make_shared<Packet>();
  p->meta.set_sequence(k);
  Eigen::Quaterniond q(Eigen::Matrix3d(pose.topLeftCorner<3, 3>()));
  p->message = MakeRef(k, "A", k, pose.topRightCorner<3, 1>(), q);
  p->Add("bev", std::move(bev), "CXY");
  return p;
}

// Channel 0 hot at (row 4, col 5) = metric (0.5, 1.5); channel 1 hot at (1, 1) = (-2.5, -2.5).
at::Tensor HotBev() {
  at::Tensor bev = at::zeros({2, 8, 8});
  bev[0][4][5] = 1.0f;
  bev[1][1][1] = 1.0f;
  return bev;
}

// The present's view of the past map, for `delta` = the present pose in the past frame.
at::Tensor WarpedPast(const Eigen::Matrix4d& delta, TemporalBufferOptions::Sampling sampling) {
  DirectBuffer b(WarpOptions(2, sampling));
  EXPECT_TRUE(b.Open().ok());
  const Eigen::Matrix4d g_past = Planar(10.0, -7.0, 0.4);
  auto first = b.Process(BevFrame(0, g_past, HotBev()));
  EXPECT_TRUE(first.ok()) << first.status();
  at::Tensor present = at::rand({2, 8, 8});
  auto out = b.Process(BevFrame(1, g_past * delta, present));
  EXPECT_TRUE(out.ok()) << out.status();
  if (!out.ok()) return {};
  EXPECT_EQ(out->size(), 1u);
  const Packet& p = *out->front();
  at::Tensor bev = p.Find("bev")->tensor;
  EXPECT_EQ(bev.sizes(), at::IntArrayRef({2, 2, 8, 8}));
  EXPECT_TRUE(at::equal(bev[1], present)) << "the present must not be resampled";
  at::Tensor valid = p.Find("frame_valid")->tensor;
  EXPECT_EQ(valid.scalar_type(), at::kByte);
  EXPECT_EQ(valid[0].item<int>(), 1);
  EXPECT_EQ(valid[1].item<int>(), 1);
  return bev[0];
}

// Expects `map` [8, 8] to be 1 at (row, col) and 0 elsewhere.
void ExpectSingleHot(const at::Tensor& map, int row, int col) {
  at::Tensor want = at::zeros({8, 8});
  if (row >= 0) want[row][col] = 1.0f;
  EXPECT_TRUE(at::allclose(map, want, 0, 1e-5)) << "want hot (" << row << ", " << col << "), got\n" << map;
}

TEST(TemporalBufferNodeTest, WarpForwardTwoCells) {
  for (auto sampling : {TemporalBufferOptions::BILINEAR, TemporalBufferOptions::NEAREST}) {
    // The ego drove 2 m forward: (0.5, 1.5) is now at (-1.5, 1.5), row 2, col 5; the
    // channel-1 cell (-2.5, -2.5) moves to x = -4.5, off the grid.
    at::Tensor past = WarpedPast(Planar(2, 0, 0), sampling);
    ExpectSingleHot(past[0], 2, 5);
    ExpectSingleHot(past[1], -1, -1);
  }
}

TEST(TemporalBufferNodeTest, WarpTurnLeftNinetyDegrees) {
  // Yaw +90 deg in place: p_present = R^T p = (y, -x): (0.5, 1.5) -> (1.5, -0.5), row 5,
  // col 3; (-2.5, -2.5) -> (-2.5, 2.5), row 1, col 6.
  at::Tensor past = WarpedPast(Planar(0, 0, M_PI / 2), TemporalBufferOptions::BILINEAR);
  ExpectSingleHot(past[0], 5, 3);
  ExpectSingleHot(past[1], 1, 6);
}

TEST(TemporalBufferNodeTest, WarpForwardThenTurn) {
  // 2 m forward then +90 deg: (0.5, 1.5) - (2, 0) = (-1.5, 1.5) -> (1.5, 1.5), row 5, col 5;
  // (-4.5, -2.5) -> (-2.5, 4.5): off the grid.
  at::Tensor past = WarpedPast(Planar(2, 0, M_PI / 2), TemporalBufferOptions::BILINEAR);
  ExpectSingleHot(past[0], 5, 5);
  ExpectSingleHot(past[1], -1, -1);
}

TEST(TemporalBufferNodeTest, WarpHalfCellSplitsBilinearly) {
  // 0.5 m forward: the point x = 0.5 lands on x = 0.0, the border of rows 3 and 4, so the
  // bilinear warp spreads the hot cell evenly over both.
  at::Tensor past = WarpedPast(Planar(0.5, 0, 0), TemporalBufferOptions::BILINEAR);
  at::Tensor want = at::zeros({8, 8});
  want[3][5] = 0.5f;
  want[4][5] = 0.5f;
  EXPECT_TRUE(at::allclose(past[0], want, 0, 1e-5)) << past[0];
}

TEST(TemporalBufferNodeTest, WarpWindowOfThreeWithFirstFramesRule) {
  // Ego 1 m forward per frame. At frame 2 the hot cell of frame 0 is at x = 0.5 - 2 (row 2),
  // frame 1's at x = 0.5 - 1 (row 3); frame 0 of the scene gives [f0, f0, f0].
  DirectBuffer b(WarpOptions(3, TemporalBufferOptions::BILINEAR));
  ASSERT_TRUE(b.Open().ok());
  std::vector<at::Tensor> outs;
  for (int k = 0; k < 3; ++k) {
    auto out = b.Process(BevFrame(k, Planar(20.0 + k, 3.0, 0.0), HotBev()));
    ASSERT_TRUE(out.ok()) << out.status();
    outs.push_back(out->front()->Find("bev")->tensor);
    at::Tensor valid = out->front()->Find("frame_valid")->tensor;
    for (int s = 0; s < 3; ++s) EXPECT_EQ(valid[s].item<int>(), s >= 2 - k ? 1 : 0) << k << " " << s;
  }
  for (int s = 0; s < 3; ++s) EXPECT_TRUE(at::equal(outs[0][s], HotBev())) << "frame 0, slot " << s;
  ExpectSingleHot(outs[1][0][0], 3, 5);  // repeat of frame 0, warped like frame 0
  ExpectSingleHot(outs[1][1][0], 3, 5);
  ExpectSingleHot(outs[2][0][0], 2, 5);
  ExpectSingleHot(outs[2][1][0], 3, 5);
  ExpectSingleHot(outs[2][2][0], 4, 5);
}

TEST(TemporalBufferNodeTest, WarpRejectsAMapOfTheWrongSize) {
  DirectBuffer b(WarpOptions(2, TemporalBufferOptions::BILINEAR));
  ASSERT_TRUE(b.Open().ok());
  auto out = b.Process(BevFrame(0, Planar(0, 0, 0), at::zeros({2, 8, 6})));
  ASSERT_FALSE(out.ok());
  // X and Y are the buffer's grid (8 x 8 cells), bound from its options in the port's type.
  EXPECT_NE(out.status().message().find("input FRAME: tensor 'bev' must be float32 [C, 8, 8], got Float [2, 8, 6]"),
            std::string::npos)
      << out.status();
}

}  // namespace
}  // namespace tbp::stages
