// The registries and the plugin loader, with real plugin libraries built by this project
// (plugins/testing): one good, one built for another ABI, one without entry points, one
// that registers a duplicate name.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/plugin_loader.h"
#include "core/registry.h"
#include "stages/demo/demo_options.pb.h"
#include "stages/demo/tensor_op.h"
#include "tbp_build_config.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

std::string PluginPath(const std::string& name) { return std::string(TBP_TEST_PLUGIN_DIR) + "/lib" + name + ".so"; }

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

class DummyNode final : public Node {
 public:
  static NodeContract Contract() { return NodeContract().Output("OUT", kTensorsType); }
  Status Process(ProcessContext&) override { return StopStatus(); }
};

TEST(RegistryTest, DuplicateNodeNameIsAnError) {
  NodeTypeInfo info{"RegistryTestDummy", &DummyNode::Contract, [] { return std::make_unique<DummyNode>(); }, "test A"};
  ASSERT_TRUE(NodeRegistry::Global().Register(info).ok());
  info.origin = "test B";
  Status s = NodeRegistry::Global().Register(info);
  EXPECT_EQ(s.code(), StatusCode::kAlreadyExists);
  EXPECT_CONTAINS(s.message(), "node type 'RegistryTestDummy' is registered twice (test A and test B)");
  EXPECT_TRUE(NodeRegistry::Global().StartupStatus().ok()) << "built-in stages have unique names";
}

TEST(RegistryTest, ImplementationLookupAndOptionTypeCheck) {
  auto missing = ImplementationRegistry::Global().Lookup(stages::kTensorOpInterface, "nope");
  ASSERT_FALSE(missing.ok());
  EXPECT_CONTAINS(missing.status().message(), "no TensorOp implementation named 'nope'");
  EXPECT_CONTAINS(missing.status().message(), "clamp");

  google::protobuf::Any wrong;
  wrong.PackFrom(ScaleOptions());
  auto bad = CreateImplementation(stages::kTensorOpInterface, "clamp", &wrong);
  ASSERT_FALSE(bad.ok());
  EXPECT_CONTAINS(bad.status().message(), "takes options tbp.ClampOpOptions, got tbp.ScaleOptions");
  auto none = CreateImplementation(stages::kTensorOpInterface, "relu", &wrong);
  EXPECT_CONTAINS(none.status().message(), "'relu' takes no options");

  ClampOpOptions clamp;
  clamp.set_min(2);
  clamp.set_max(1);
  google::protobuf::Any inverted;
  inverted.PackFrom(clamp);
  auto rejected = CreateImplementation(stages::kTensorOpInterface, "clamp", &inverted);
  EXPECT_CONTAINS(rejected.status().message(), "clamp min 2 > max 1");
}

TEST(PluginLoaderTest, LoadsARealPluginAndItsNodeRunsInAGraph) {
  auto loaded = LoadPlugin(PluginPath("tbp_test_plugin"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_NE(NodeRegistry::Global().Find("PluginOffsetNode"), nullptr);
  EXPECT_EQ(NodeRegistry::Global().Find("PluginOffsetNode")->origin, "plugin " + loaded->path);
  EXPECT_NE(ImplementationRegistry::Global().Find(stages::kTensorOpInterface, "square"), nullptr);
  // Loading again is a no-op, not a duplicate registration.
  auto again = LoadPlugin(PluginPath("tbp_test_plugin"));
  EXPECT_TRUE(again.ok()) << again.status();

  // The plugin's own options type parses now, and the swapped TensorOp runs.
  TestLog::Get().Clear();
  RunResult r = RunText(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 3 shape: [4] } } }
    node { name: "offset" node: "PluginOffsetNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:o"
      options { [type.googleapis.com/tbp.testing.OffsetOptions] { offset: 2 } } }
    node { name: "op" node: "TensorOpNode" input_stream: "TENSOR:o" output_stream: "TENSOR:sq"
      options { [type.googleapis.com/tbp.TensorOpOptions] { impl: "square" } } }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:sq" }
  )pb");
  ASSERT_TRUE(r.status.ok()) << r.status;
  auto recs = TestLog::Get().Records("sink");
  ASSERT_EQ(recs.size(), 3u);
  for (const auto& rec : recs) {
    at::Generator gen = at::detail::createCPUGenerator(rec.sequence);
    at::Tensor x = at::randn({4}, gen, at::kFloat);
    EXPECT_TRUE(at::allclose(rec.x, (x + 2) * (x + 2)));
  }
}

TEST(PluginLoaderTest, ResolveGraphLoadsPluginsNamedInTheConfigBeforeParsingOptions) {
  const std::string dir = ::testing::TempDir() + "/tbp_plugin_cfg";
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/g.pbtxt") << R"pb(
    plugin { path: "libtbp_test_plugin.so" }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw" }
    node { name: "offset" node: "PluginOffsetNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:o"
      options { [type.googleapis.com/tbp.testing.OffsetOptions] { offset: 2 } } }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:o" }
  )pb";
  GraphSources sources;
  sources.graph_path = dir + "/g.pbtxt";
  sources.plugin_dirs = {TBP_TEST_PLUGIN_DIR};
  auto config = ResolveGraph(sources);
  ASSERT_TRUE(config.ok()) << config.status();
  ASSERT_EQ(config->plugin_size(), 1);
  EXPECT_TRUE(std::filesystem::path(config->plugin(0).path()).is_absolute());
  EXPECT_TRUE(BuildGraph(*config).ok());
}

TEST(PluginLoaderTest, MissingFileNamesTheLibraryAndWhereItLooked) {
  auto r = LoadPlugin("libtbp_no_such_plugin.so", {"/nonexistent/dir"});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_CONTAINS(r.status().message(), "plugin library 'libtbp_no_such_plugin.so' not found");
  EXPECT_CONTAINS(r.status().message(), "/nonexistent/dir/libtbp_no_such_plugin.so");
}

TEST(PluginLoaderTest, LibraryWithoutEntryPointsIsRefused) {
  auto r = LoadPlugin(PluginPath("tbp_test_not_a_plugin"));
  ASSERT_FALSE(r.ok());
  EXPECT_CONTAINS(r.status().message(),
                  "libtbp_test_not_a_plugin.so' is not a tbp plugin: missing symbol tbp_plugin_abi_version");
}

TEST(PluginLoaderTest, AbiMismatchIsRefusedBeforeRegistration) {
  auto r = LoadPlugin(PluginPath("tbp_test_abi_mismatch_plugin"));  // its register() aborts
  ASSERT_FALSE(r.ok());
  EXPECT_CONTAINS(r.status().message(), "libtbp_test_abi_mismatch_plugin.so' was built for plugin ABI " +
                                            std::to_string(TBP_PLUGIN_ABI_VERSION + 100) + ", this tbp has ABI " +
                                            std::to_string(TBP_PLUGIN_ABI_VERSION));
}

TEST(PluginLoaderTest, DuplicateRegistrationFromAPluginNamesBoth) {
  auto r = LoadPlugin(PluginPath("tbp_test_duplicate_node_plugin"));
  ASSERT_FALSE(r.ok());
  EXPECT_CONTAINS(r.status().message(), "libtbp_test_duplicate_node_plugin.so'");
  EXPECT_CONTAINS(r.status().message(), "node type 'GatherNode' is registered twice (built-in and plugin");
}

TEST(PluginLoaderTest, DlopenFailureIsReported) {
  const std::string path = ::testing::TempDir() + "/libtbp_garbage.so";
  std::ofstream(path) << "this is not an ELF file";
  auto r = LoadPlugin(path);
  ASSERT_FALSE(r.ok());
  EXPECT_CONTAINS(r.status().message(), "libtbp_garbage.so' cannot be loaded");
}

}  // namespace
}  // namespace tbp::testing
