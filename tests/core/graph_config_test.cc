// Config validation (every error names the node and the field or stream), overlays and
// --set overrides.
#include <gtest/gtest.h>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/run_outputs.h"
#include "stages/demo/demo_options.pb.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

constexpr const char* kValid = R"pb(
  name: "valid"
  node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
    options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 2 } } }
  node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:scaled"
    options { [type.googleapis.com/tbp.ScaleOptions] { factor: 2 } } }
  node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:scaled" }
)pb";

// The build error for `text`, which must not build.
std::string BuildError(const std::string& text) {
  auto config = ParseGraphText(text, "g.pbtxt");
  if (!config.ok()) return config.status().message();
  auto graph = BuildGraph(*config);
  EXPECT_FALSE(graph.ok()) << "expected an invalid graph";
  return graph.ok() ? "" : graph.status().message();
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "in: " << (haystack)

TEST(GraphConfigTest, ValidGraphBuildsInTopologicalOrder) {
  auto config = ParseGraphText(kValid, "g.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  ASSERT_TRUE(graph.ok()) << graph.status();
  ASSERT_EQ(graph->nodes.size(), 3u);
  EXPECT_EQ(graph->nodes[0].name, "source");
  EXPECT_EQ(graph->nodes[2].name, "sink");
  EXPECT_EQ(graph->sinks, std::vector<int>{2});
}

TEST(GraphConfigTest, UnknownNodeType) {
  std::string e = BuildError(Replace(kValid, "\"ScaleNode\"", "\"ScaelNode\""));
  EXPECT_CONTAINS(e, "node 'scale': unknown node type 'ScaelNode'");
  EXPECT_CONTAINS(e, "ScaleNode");  // lists the registered types
}

TEST(GraphConfigTest, UnknownOptionFieldNamesNodeLineAndField) {
  std::string e = BuildError(Replace(kValid, "factor: 2", "factr: 2"));
  EXPECT_CONTAINS(e, "g.pbtxt:6:");
  EXPECT_CONTAINS(e, "node 'scale'");
  EXPECT_CONTAINS(e, "factr");
}

TEST(GraphConfigTest, StreamNobodyProduces) {
  std::string e = BuildError(Replace(kValid, "input_stream: \"TENSOR:scaled\"", "input_stream: \"TENSOR:scaeld\""));
  EXPECT_CONTAINS(e, "node 'sink' input_stream 'TENSOR:scaeld': no node produces stream 'scaeld'");
  EXPECT_CONTAINS(e, "no node consumes stream 'scaled'");
}

TEST(GraphConfigTest, StreamNobodyConsumes) {
  std::string e = BuildError(
      std::string(kValid) +
      R"pb(node { name: "extra" node: "ScaleNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:dangling" })pb");
  EXPECT_CONTAINS(e, "node 'extra' output_stream 'TENSOR:dangling': no node consumes stream 'dangling'");
}

TEST(GraphConfigTest, PortTypeMismatch) {
  std::string e = BuildError(R"pb(
    node { name: "src" node: "OtherTypeSource" output_stream: "OUT:o" }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:o" }
  )pb");
  EXPECT_CONTAINS(e, "stream 'o': node 'src' output OUT is Other, but node 'sink' input TENSOR expects Tensors");
}

TEST(GraphConfigTest, Cycle) {
  std::string e = BuildError(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw" }
    node { name: "add" node: "AddNode" input_stream: "A:raw" input_stream: "B:loop" output_stream: "SUM:s" }
    node { name: "a" node: "ScaleNode" input_stream: "TENSOR:s" output_stream: "TENSOR:t" }
    node { name: "b" node: "FaultInjectNode" input_stream: "IN:t" output_stream: "OUT:loop" }
  )pb");
  EXPECT_CONTAINS(e, "graph has a cycle");
  // Any rotation of the cycle is a correct answer; each edge must be named.
  EXPECT_CONTAINS(e, "'add' -> 'a'");
  EXPECT_CONTAINS(e, "'a' -> 'b'");
  EXPECT_CONTAINS(e, "'b' -> 'add'");
}

TEST(GraphConfigTest, DuplicateNodeName) {
  std::string e = BuildError(std::string(kValid) +
                             R"pb(node { name: "scale" node: "RecordingSink" input_stream: "TENSOR:raw" })pb");
  EXPECT_CONTAINS(e, "node name 'scale' is used twice");
}

TEST(GraphConfigTest, WrongOptionsTypeUnknownTagAndUnconnectedPort) {
  std::string e = BuildError(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw" }
    node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:raw" output_stream: "OUT:x"
      options { [type.googleapis.com/tbp.SplitOptions] { dim: 1 } } }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:x" }
  )pb");
  EXPECT_CONTAINS(e, "node 'scale' field options: type tbp.SplitOptions, but ScaleNode takes tbp.ScaleOptions");
  EXPECT_CONTAINS(e, "node 'scale' output_stream 'OUT:x': ScaleNode has no output port OUT (ports: TENSOR)");
  EXPECT_CONTAINS(e, "node 'scale' output_stream: port TENSOR (Tensors) is not connected");
}

TEST(GraphConfigTest, ConcurrencyOverrideOfASerialNodeIsRefused) {
  std::string e = BuildError(
      Replace(kValid, "node: \"RecordingSink\"", "node: \"RecordingSink\"") +
      R"pb(node { name: "mean" node: "RunningMeanNode" input_stream: "TENSOR:raw" output_stream: "MEAN:m" max_concurrency: 4 }
                                  node { name: "sink2" node: "RecordingSink" input_stream: "TENSOR:m" })pb");
  EXPECT_CONTAINS(e, "node 'mean' field max_concurrency: RunningMeanNode is serial, ordered and cannot run 4 at once");
}

// kValid writes each node's type under the field's old name, `node:`; the loader reads it as `type`.
TEST(GraphConfigTest, TheOldNameOfTheTypeFieldStillLoads) {
  auto old_name = ParseGraphText(kValid, "g.pbtxt");
  ASSERT_TRUE(old_name.ok()) << old_name.status();
  EXPECT_EQ(old_name->node(1).type(), "ScaleNode");
  EXPECT_FALSE(old_name->node(1).has_node()) << "moved into type";
  std::string new_text = kValid;
  for (size_t at; (at = new_text.find(" node: ")) != std::string::npos;) new_text.replace(at, 7, " type: ");
  auto new_name = ParseGraphText(new_text, "g.pbtxt");
  ASSERT_TRUE(new_name.ok()) << new_name.status();
  EXPECT_EQ(new_name->DebugString(), old_name->DebugString());

  // A config made in code with the old field builds, and an overlay made so retypes its node.
  GraphConfig in_code = *new_name;
  in_code.mutable_node(1)->clear_type();
  in_code.mutable_node(1)->set_node("ScaleNode");
  auto built = BuildGraph(in_code);
  EXPECT_TRUE(built.ok()) << built.status();
  GraphConfig overlay;
  NodeConfig* retyped = overlay.add_node();
  retyped->set_name("scale");
  retyped->set_node("TensorOpNode");
  ASSERT_TRUE(MergeOverlay(&in_code, overlay).ok());
  EXPECT_EQ(in_code.node(1).type(), "TensorOpNode");
  EXPECT_FALSE(in_code.node(1).has_node());
  EXPECT_FALSE(in_code.node(1).has_options()) << "a new type drops the old type's options";

  auto resolved = ResolvedConfigText(*old_name);
  ASSERT_TRUE(resolved.ok());
  EXPECT_CONTAINS(*resolved, "type: \"ScaleNode\"");
  EXPECT_EQ(resolved->find("node: \""), std::string::npos) << *resolved;

  // A run folder written before the rename still matches its graph on --resume, another graph does not.
  std::string earlier = *resolved;
  for (size_t at; (at = earlier.find(" type: ")) != std::string::npos;) earlier.replace(at, 7, " node: ");
  EXPECT_EQ(IsResolvedConfig(earlier, *old_name).value(), true);
  EXPECT_EQ(IsResolvedConfig(Replace(earlier, "factor: 2", "factor: 3"), *old_name).value(), false);
  EXPECT_EQ(IsResolvedConfig("not { a graph", *old_name).value(), false);
}

TEST(GraphConfigTest, BothNamesOfTheTypeFieldMustAgree) {
  auto both = ParseGraphText(R"pb(node { name: "scale" type: "ScaleNode" node: "SplitNode" })pb", "g.pbtxt");
  ASSERT_FALSE(both.ok());
  EXPECT_CONTAINS(
      both.status().message(),
      "g.pbtxt: node 'scale' sets type \"ScaleNode\" and, under its old name, node \"SplitNode\"; keep one");
  auto same = ParseGraphText(R"pb(node { name: "scale" type: "ScaleNode" node: "ScaleNode" })pb", "g.pbtxt");
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_EQ(same->node(0).type(), "ScaleNode");
}

TEST(GraphConfigTest, OverlayMergesByNodeName) {
  auto base = ParseGraphText(kValid, "base");
  ASSERT_TRUE(base.ok());
  auto overlay = ParseGraphText(R"pb(
    executor { max_in_flight: 9 }
    node { name: "scale" options { [type.googleapis.com/tbp.ScaleOptions] { factor: 5 } } }
    node { name: "sink" input_stream: "TENSOR:more" }
    node { name: "more" node: "ScaleNode" input_stream: "TENSOR:scaled" output_stream: "TENSOR:more" }
  )pb",
                                "overlay");
  ASSERT_TRUE(overlay.ok()) << overlay.status();
  ASSERT_TRUE(MergeOverlay(&*base, *overlay).ok());
  EXPECT_EQ(base->executor().max_in_flight(), 9);
  ASSERT_EQ(base->node_size(), 4);
  ScaleOptions scale;
  ASSERT_TRUE(base->node(1).options().UnpackTo(&scale));
  EXPECT_EQ(scale.factor(), 5);
  EXPECT_EQ(base->node(2).type(), "RecordingSink") << "type kept";
  EXPECT_EQ(base->node(2).input_stream(0), "TENSOR:more") << "streams replaced";
  ASSERT_EQ(base->node(2).input_stream_size(), 1);
  auto graph = BuildGraph(*base);
  EXPECT_TRUE(graph.ok()) << graph.status();
}

TEST(GraphConfigTest, OverlayReplacesRepeatedOptionFieldsAndCanRemoveNodes) {
  auto base = ParseGraphText(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 2 shape: [1, 2, 3] seed: 4 } } }
    node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:raw" output_stream: "TENSOR:scaled" }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:scaled" }
  )pb",
                             "base");
  ASSERT_TRUE(base.ok());
  auto overlay = ParseGraphText(R"pb(
    node { name: "source" options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { shape: [7] } } }
    node { name: "scale" remove: true }
    node { name: "sink" input_stream: "TENSOR:raw" }
  )pb",
                                "overlay");
  ASSERT_TRUE(overlay.ok());
  ASSERT_TRUE(MergeOverlay(&*base, *overlay).ok());
  SyntheticTensorSourceOptions src;
  ASSERT_TRUE(base->node(0).options().UnpackTo(&src));
  EXPECT_EQ(src.shape_size(), 1);
  EXPECT_EQ(src.shape(0), 7);
  EXPECT_EQ(src.seed(), 4) << "fields the overlay does not set are kept";
  EXPECT_EQ(base->node_size(), 2);
  EXPECT_TRUE(BuildGraph(*base).ok());
}

TEST(GraphConfigTest, OverlayMergesImplOptionsOfOneTypeAndReplacesAnother) {
  const char* base_text = R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw" }
    node { name: "op" node: "TensorOpNode" input_stream: "TENSORS:raw" output_stream: "TENSORS:out"
      options { [type.googleapis.com/tbp.TensorOpOptions] {
        impl: "clamp" impl_options { [type.googleapis.com/tbp.ClampOpOptions] { min: -2 max: 3 } } } } }
  )pb";
  auto impl_of = [](const GraphConfig& config) {
    TensorOpOptions op;
    EXPECT_TRUE(config.node(1).options().UnpackTo(&op));
    return op;
  };
  // Same implementation options type: merged field by field.
  auto same = ParseGraphText(base_text, "base");
  ASSERT_TRUE(same.ok());
  auto patch = ParseGraphText(R"pb(
    node { name: "op" options { [type.googleapis.com/tbp.TensorOpOptions] {
      impl_options { [type.googleapis.com/tbp.ClampOpOptions] { max: 5 } } } } }
  )pb",
                              "overlay");
  ASSERT_TRUE(patch.ok());
  ASSERT_TRUE(MergeOverlay(&*same, *patch).ok());
  ClampOpOptions clamp;
  ASSERT_TRUE(impl_of(*same).impl_options().UnpackTo(&clamp));
  EXPECT_EQ(clamp.min(), -2) << "kept from the base";
  EXPECT_EQ(clamp.max(), 5);
  // Another type, even empty: replaced whole, none of the base's bytes left behind.
  auto other = ParseGraphText(base_text, "base");
  ASSERT_TRUE(other.ok());
  auto swap = ParseGraphText(R"pb(
    node { name: "op" options { [type.googleapis.com/tbp.TensorOpOptions] {
      impl: "scale_op" impl_options { [type.googleapis.com/tbp.ScaleOptions] {} } } } }
  )pb",
                             "overlay");
  ASSERT_TRUE(swap.ok());
  ASSERT_TRUE(MergeOverlay(&*other, *swap).ok());
  const TensorOpOptions op = impl_of(*other);
  EXPECT_EQ(op.impl(), "scale_op");
  EXPECT_TRUE(op.impl_options().Is<ScaleOptions>());
  EXPECT_TRUE(op.impl_options().value().empty()) << "the ClampOpOptions bytes survived the swap";
}

TEST(GraphConfigTest, SetOverridesOneField) {
  auto config = ParseGraphText(kValid, "g");
  ASSERT_TRUE(config.ok());
  ASSERT_TRUE(ApplySet(&*config, "scale.factor=3.5").ok());
  ASSERT_TRUE(ApplySet(&*config, "source.shape=[2, 2]").ok());
  ASSERT_TRUE(ApplySet(&*config, "executor.max_in_flight=2").ok());
  ASSERT_TRUE(ApplySet(&*config, "executor.on_error=CANCEL").ok());
  ASSERT_TRUE(ApplySet(&*config, "sink.max_concurrency=2").ok());
  ScaleOptions scale;
  ASSERT_TRUE(config->node(1).options().UnpackTo(&scale));
  EXPECT_DOUBLE_EQ(scale.factor(), 3.5);
  SyntheticTensorSourceOptions src;
  ASSERT_TRUE(config->node(0).options().UnpackTo(&src));
  EXPECT_EQ(src.shape_size(), 2);
  EXPECT_EQ(src.num_samples(), 2) << "other fields kept";
  EXPECT_EQ(config->executor().max_in_flight(), 2);
  EXPECT_EQ(config->executor().on_error(), CANCEL);
  EXPECT_EQ(config->node(2).max_concurrency(), 2);
}

TEST(GraphConfigTest, SetErrorsNameTheProblem) {
  auto config = ParseGraphText(kValid, "g");
  ASSERT_TRUE(config.ok());
  Status s = ApplySet(&*config, "scale.factr=3");
  EXPECT_CONTAINS(s.message(), "node 'scale'");
  EXPECT_CONTAINS(s.message(), "tbp.ScaleOptions has no field 'factr' (fields: factor)");
  s = ApplySet(&*config, "nobody.factor=3");
  EXPECT_CONTAINS(s.message(), "no node named 'nobody'");
  s = ApplySet(&*config, "scale.factor=abc");
  EXPECT_CONTAINS(s.message(), "value 'abc' is not valid for field 'factor'");
  s = ApplySet(&*config, "scale");
  EXPECT_CONTAINS(s.message(), "expected target.field=value");
}

TEST(GraphConfigTest, PluginPathsAreFoundWithoutParsingOptions) {
  auto paths = ScanPluginPaths(R"pb(
    name: "x"  # a comment with a brace {
    plugin { path: "libfirst.so" }
    node { name: "n" options { [type.googleapis.com/tbp.NotLoadedYet] { whatever: 1 } } }
    plugin: { path: 'second.so' }
  )pb",
                               "g");
  ASSERT_TRUE(paths.ok()) << paths.status();
  EXPECT_EQ(*paths, (std::vector<std::string>{"libfirst.so", "second.so"}));
}

}  // namespace
}  // namespace tbp::testing
