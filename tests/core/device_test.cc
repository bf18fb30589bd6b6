// executor.device: what each text resolves to in this build, and the graph that asks for a
// device it cannot have is refused before it starts, with an error that quotes the text.
#include <gtest/gtest.h>

#include <cstdlib>

#include "core/device.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

constexpr const char* kGraph = R"pb(
  name: "device"
  node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
    options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 1 } } }
  node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:scaled" }
  node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:scaled" }
)pb";

std::string ResolveError(const std::string& text) {
  StatusOr<c10::Device> device = ResolveDevice(text);
  EXPECT_FALSE(device.ok()) << text << " resolved to " << (device.ok() ? device->str() : "");
  return device.ok() ? "" : device.status().message();
}

TEST(DeviceTest, CpuIsTheDefaultAndResolves) {
  EXPECT_EQ(ExecutorConfig().device(), "cpu");
  StatusOr<c10::Device> device = ResolveDevice("cpu");
  ASSERT_TRUE(device.ok()) << device.status();
  EXPECT_TRUE(device->is_cpu());
  auto config = ParseGraphText(kGraph, "g.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_TRUE(BuildGraph(*config).ok());
}

TEST(DeviceTest, MalformedTextsAreRefusedByName) {
  for (const char* text : {"gpu", "CUDA", "cuda:", "cuda:x", "cuda:-1", "cpu:0", ""}) {
    EXPECT_EQ(ResolveError(text), std::string("executor.device '") + text + "': expected cpu, cuda or cuda:N");
  }
}

// The default build has no CUDA; the CUDA configuration on a machine without a GPU sees none.
// Either way a GPU is refused with a reason a user can act on.
TEST(DeviceTest, CudaIsRefusedWithTheReason) {
  for (const char* text : {"cuda", "cuda:1"}) {
    const std::string error = ResolveError(text);
    EXPECT_CONTAINS(error, std::string("executor.device '") + text + "'");
    if (!BuildHasCuda()) {
      EXPECT_CONTAINS(error, "this build of tbp has no CUDA (build the CUDA configuration");
    } else {
      EXPECT_CONTAINS(error, "CUDA_VISIBLE_DEVICES");
    }
  }
}

TEST(DeviceTest, AGraphOnAnUnavailableDeviceDoesNotBuild) {
  auto config = ParseGraphText(kGraph, "g.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  ASSERT_TRUE(ApplySet(&*config, "executor.device=cuda:0").ok());
  auto graph = BuildGraph(*config);
  ASSERT_FALSE(graph.ok());
  EXPECT_CONTAINS(graph.status().message(), "executor.device 'cuda:0'");
  ASSERT_TRUE(ApplySet(&*config, "executor.device=tpu").ok());
  graph = BuildGraph(*config);
  ASSERT_FALSE(graph.ok());
  EXPECT_CONTAINS(graph.status().message(), "executor.device 'tpu': expected cpu, cuda or cuda:N");
}

}  // namespace
}  // namespace tbp::testing
