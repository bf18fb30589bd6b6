// Where a run's tensors live and in what precision it computes, as far as a CPU-only build can
// show it: the run's device reaches every node's Open, a model tensor on the wrong device
// fails the node's input check (except on an input the node uploads itself), the moves are
// no-ops on the host, reduced-precision outputs come back as float32, and BF16 is refused
// where it cannot run. The moves to and from a GPU run in the CUDA configuration's GPU tests.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "core/device.h"
#include "core/device_transfer.h"
#include "core/emitted_packets.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/input_tensor.h"
#include "core/port_type_check.h"
#include "core/registry.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

const c10::Device kGpu(c10::DeviceType::CUDA, 0);

NodeContract TwoPortContract() {
  return NodeContract("test")
      .TensorInput("IMAGES", "image: compute[3, H, W]")
      .TensorInput("BEV", "bev: compute[C, X, Y]; valid?: uint8[]")
      .UploadsInput("IMAGES");
}

std::vector<std::vector<PacketPtr>> Packets(const at::Tensor& image, const at::Tensor& bev) {
  auto images = std::make_shared<Packet>();
  images->Add("image", image);
  auto bevs = std::make_shared<Packet>();
  bevs->Add("bev", bev).Add("valid", at::ones({}, at::kByte));
  return {{images}, {bevs}};
}

TEST(PlacementTest, AModelTensorOnTheHostFailsTheInputCheckOfAGpuRun) {
  const NodeContract contract = TwoPortContract();
  StatusOr<std::vector<PortTensors>> types = ResolveInputTypes("Two", contract, nullptr);
  ASSERT_TRUE(types.ok()) << types.status();
  const auto packets = Packets(at::zeros({3, 4, 5}), at::zeros({2, 6, 7}));
  // On a CPU run host tensors are where they belong.
  EXPECT_TRUE(CheckInputTensors(contract, *types, packets, kExecutorComputeDtype).ok());
  // On a GPU run the uploading input may hold host images and the uint8 mask is not a model
  // tensor, but bev is, and it is on the host.
  const Status s = CheckInputTensors(contract, *types, packets, kExecutorComputeDtype, kGpu);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(),
            "input BEV: tensor 'bev' is a model tensor on cpu, the run's device is cuda:0 (a node before this "
            "one moved it off the device)");
}

TEST(PlacementTest, ABatchOfTheTrainerIsCheckedTheSameWay) {
  const NodeContract contract = TwoPortContract();
  StatusOr<std::vector<PortTensors>> types = ResolveInputTypes("Two", contract, nullptr);
  ASSERT_TRUE(types.ok()) << types.status();
  using Batch = std::map<std::string, at::Tensor>;
  const std::vector<Batch> batches = {Batch{{"image", at::zeros({2, 3, 4, 5})}},
                                      Batch{{"bev", at::zeros({2, 2, 6, 7})}}};
  EXPECT_TRUE(CheckBatchTensors(contract, *types, batches, kExecutorComputeDtype).ok());
  EXPECT_CONTAINS(CheckBatchTensors(contract, *types, batches, kExecutorComputeDtype, kGpu).message(),
                  "input BEV: tensor 'bev' is a model tensor on cpu, the run's device is cuda:0");
}

TEST(PlacementTest, MovesOnTheHostAreNoOpsThatKeepTheTensor) {
  const at::Tensor t = at::arange(6, at::kFloat).view({2, 3});
  const c10::Device cpu(c10::DeviceType::CPU);
  EXPECT_TRUE(ToDevice(t, cpu).is_same(t));
  EXPECT_TRUE(ToHost(t).is_same(t));
  EXPECT_FALSE(ToDevice(at::Tensor(), kGpu).defined());  // nothing to move
  auto packet = std::make_shared<Packet>();
  packet->Add("x", t);
  const PacketPtr shared = packet;
  EXPECT_EQ(OnHost(shared).get(), shared.get());  // all on the host: the packet itself
  SynchronizeDevice(cpu);                         // nothing queued on a CPU; must return
  EXPECT_EQ(PeakDeviceMemoryBytes(cpu), 0);
}

TEST(PlacementTest, TheRunsDeviceIsARunParameterAndTheCpuWhenUnset) {
  RunParams params;
  EXPECT_TRUE(RunDevice(params).is_cpu());
  params.values[kRunDeviceParam] = "cuda:1";
  EXPECT_EQ(RunDevice(params), c10::Device(c10::DeviceType::CUDA, 1));
}

// A node that records the device its Open was given.
class DeviceProbeNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test: records the run's device").Input("TENSOR", kTensorsType).Output("TENSOR", kTensorsType);
  }
  Status Open(OpenContext& ctx) override {
    seen() = ctx.params().Get(kRunDeviceParam);
    return OkStatus();
  }
  Status Process(ProcessContext& ctx) override { return ctx.Emit("TENSOR", ctx.InputPtr("TENSOR")); }
  static std::string& seen() {
    static std::string device;
    return device;
  }
};
TBP_REGISTER_NODE(DeviceProbeNode);

constexpr const char* kGraph = R"pb(
  name: "placement"
  node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
    options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 2 } } }
  node { name: "probe" node: "DeviceProbeNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:out" }
  node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:out" }
  profiler { enabled: true }
)pb";

TEST(PlacementTest, EveryNodesOpenGetsTheResolvedDeviceAndTheProfileRecordsIt) {
  auto config = ParseGraphText(kGraph, "g.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  ASSERT_TRUE(graph.ok()) << graph.status();
  DeviceProbeNode::seen().clear();
  RunParams params;
  const RunResult result = RunGraph(*graph, params);
  ASSERT_TRUE(result.status.ok()) << result.status;
  EXPECT_EQ(DeviceProbeNode::seen(), "cpu");
  EXPECT_EQ(result.profile.device(), "cpu");
  EXPECT_EQ(result.profile.precision(), "FP32");
  EXPECT_EQ(result.profile.peak_device_memory_bytes(), 0);
}

TEST(PlacementTest, Bf16IsRefusedOffACudaDeviceAndAnUnknownPrecisionByName) {
  auto config = ParseGraphText(kGraph, "g.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  ASSERT_TRUE(ApplySet(&*config, "executor.precision=BF16").ok());
  auto graph = BuildGraph(*config);
  ASSERT_FALSE(graph.ok());
  EXPECT_CONTAINS(graph.status().message(),
                  "executor.precision BF16 runs on a CUDA device only (executor.device 'cpu'): the CPU's BF16 "
                  "path is not built");
}

TEST(PlacementTest, ReducedPrecisionOutputsComeBackAsFloat32AndTheRestIsShared) {
  auto mixed = std::make_shared<Packet>();
  mixed->Add("bev", at::ones({2, 2}, at::kBFloat16)).Add("mask", at::ones({2}, at::kByte));
  auto plain = std::make_shared<Packet>();
  plain->Add("x", at::ones({2}));
  const PacketPtr plain_ptr = plain;
  PortPackets ports = {{mixed}, {plain_ptr}};
  PromoteReducedFloats(&ports);
  EXPECT_EQ(ports[0][0]->Find("bev")->tensor.scalar_type(), at::kFloat);
  EXPECT_TRUE(at::equal(ports[0][0]->Find("bev")->tensor, at::ones({2, 2})));
  EXPECT_EQ(ports[0][0]->Find("mask")->tensor.scalar_type(), at::kByte);
  EXPECT_EQ(mixed->Find("bev")->tensor.scalar_type(), at::kBFloat16);  // the emitted packet is not changed
  EXPECT_EQ(ports[1][0].get(), plain_ptr.get());                       // nothing to promote: kept
}

}  // namespace
}  // namespace tbp::testing
