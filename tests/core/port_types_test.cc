// Typed tensor ports (core/port_types.h): the text a contract declares, BuildGraph's check of
// every stream (a missing tensor, a dtype, a bound dim, a symbol two inputs size differently,
// each naming both nodes and the tensor), and the runtime's check of each packet before Process.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/input_tensor.h"
#include "core/port_type_check.h"
#include "core/registry.h"
#include "stages/demo/demo_options.pb.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

ContractBinding ChannelsFromDim(const SplitOptions& o) { return ContractBinding{{{"C", o.dim()}}, {}}; }

// A source of one typed packet per sample: bev [C, 4, 5] (C from SplitOptions.dim), valid [4].
class TypedSourceNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test: typed source")
        .TensorOutput("OUT", "bev: compute[C, 4, 5]; valid: uint8[4]")
        .Options<SplitOptions>()
        .Binding<SplitOptions>(ChannelsFromDim);
  }
  Status Process(ProcessContext&) override { return StopStatus(); }
};
TBP_REGISTER_NODE(TypedSourceNode);

// Two outputs whose X differ: a consumer of both cannot have one X.
class TypedForkNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test: typed fork")
        .TensorInput("IN", "")
        .TensorOutput("A", "bev: compute[3, 4, 5]")
        .TensorOutput("B", "bev: compute[3, 7, 5]");
  }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TypedForkNode);

// Sinks that need: bev with C from the options; bev as int64; a mask; an optional mask.
class TypedSinkNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test: typed sink")
        .TensorInput("IN", "bev: compute[C, X, Y]")
        .Options<SplitOptions>()
        .Binding<SplitOptions>(ChannelsFromDim);
  }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TypedSinkNode);

class TypedIntSinkNode : public Node {
 public:
  static NodeContract Contract() { return NodeContract("test").TensorInput("IN", "bev: int64[C, 4, 5]"); }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TypedIntSinkNode);

class TypedMaskSinkNode : public Node {
 public:
  static NodeContract Contract() { return NodeContract("test").TensorInput("IN", "mask: uint8[X, Y]"); }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TypedMaskSinkNode);

class OptionalMaskSinkNode : public Node {
 public:
  static NodeContract Contract() { return NodeContract("test").TensorInput("IN", "mask?: uint8[X, Y]"); }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(OptionalMaskSinkNode);

// Reads bev on two ports: one X for both.
class TypedPairSinkNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test")
        .TensorInput("STATES", "bev: compute[C, X, Y]")
        .TensorInput("MAP", "bev: compute[C, X, Y]");
  }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TypedPairSinkNode);

// Reads x on two ports, as [R, C] on one and [C, R] on the other: one R and C for both.
class TransposedPairSinkNode : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("test").TensorInput("A", "x: float32[R, C]").TensorInput("B", "x: float32[C, R]");
  }
  Status Process(ProcessContext&) override { return OkStatus(); }
};
TBP_REGISTER_NODE(TransposedPairSinkNode);

std::string SourceInto(const std::string& consumer, int source_channels, const std::string& consumer_options = "") {
  return StrCat() << "node { name: 'source' node: 'TypedSourceNode' output_stream: 'OUT:maps' "
                  << "options { [type.googleapis.com/tbp.SplitOptions] { dim: " << source_channels << " } } }\n"
                  << "node { name: 'sink' node: '" << consumer << "' input_stream: 'IN:maps' " << consumer_options
                  << " }\n";
}

Status Build(const std::string& text) {
  StatusOr<GraphConfig> config = ParseGraphText(text, "test.pbtxt");
  if (!config.ok()) return config.status();
  return BuildGraph(*config).status();
}

TEST(PortTypes, ParsesNamesDtypesDimsOptionalsAndPasses) {
  StatusOr<PortTensors> port = ParsePortTensors(" bev: compute[T+1, 32, X, Y] ; valid?: uint8[] ");
  ASSERT_TRUE(port.ok()) << port.status();
  ASSERT_EQ(port->tensors.size(), 2u);
  EXPECT_TRUE(port->complete);
  const TensorType& bev = port->tensors[0];
  EXPECT_EQ(bev.name, "bev");
  EXPECT_EQ(bev.dtype, "compute");
  ASSERT_EQ(bev.dims.size(), 4u);
  EXPECT_EQ(bev.dims[0].symbol, "T+1");
  EXPECT_EQ(bev.dims[0].size, -1);
  EXPECT_EQ(bev.dims[1].size, 32);
  EXPECT_TRUE(port->tensors[1].optional);
  EXPECT_TRUE(port->tensors[1].dims.empty());
  EXPECT_EQ(PortTensorsText(*port), "bev: compute[T+1, 32, X, Y]; valid?: uint8[]");

  StatusOr<PortTensors> pass = ParsePortTensors("[F]...PARTS without image, mask; extra: int64[F]");
  ASSERT_TRUE(pass.ok()) << pass.status();
  EXPECT_FALSE(pass->complete);
  EXPECT_EQ(pass->passes, "PARTS");
  ASSERT_EQ(pass->passes_prefix.size(), 1u);
  EXPECT_EQ(pass->passes_prefix[0].symbol, "F");
  EXPECT_EQ(pass->passes_without, (std::vector<std::string>{"image", "mask"}));
  EXPECT_EQ(PortTensorsText(*pass), "extra: int64[F]; [F]...PARTS without image, mask");

  StatusOr<PortTensors> generic = ParsePortTensors("");
  ASSERT_TRUE(generic.ok());
  EXPECT_FALSE(generic->declared());
  EXPECT_EQ(PortTensorsText(*generic), "any tensors");
}

TEST(PortTypes, BindingSizesSymbolsAndLeavesTheRestFree) {
  StatusOr<PortTensors> port =
      BindPortTensors("bev: compute[T+1, C, X, Y]", ContractBinding{{{"C", 64}, {"X", 200}}, {}});
  ASSERT_TRUE(port.ok()) << port.status();
  EXPECT_EQ(TensorTypeText(port->tensors[0]), "compute[T+1, 64, 200, Y]");
  EXPECT_EQ(ResolvedDtype("compute", "bfloat16"), "bfloat16");
  EXPECT_EQ(ResolvedDtype("int64", "bfloat16"), "int64");
}

TEST(PortTypes, BadTextsAreNamed) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"bev: complex[C]", "unknown dtype 'complex'"},
      {"bev compute[C]", "needs 'name: dtype[dims]'"},
      {"bev: compute", "needs its dims in brackets"},
      {"bev: compute[C, 0]", "a fixed size must be positive, got 0"},
      {"bev: compute[C, x-y!]", "dim 'x-y!' is neither a number nor a symbol"},
      {"bev: compute[C]; bev: uint8[C]", "tensor 'bev' declared twice"},
      {"...", "names no input port"},
      {"a: uint8[1];; b: uint8[1]", "has an empty item"},
  };
  for (const auto& [text, want] : cases) {
    StatusOr<PortTensors> port = ParsePortTensors(text);
    ASSERT_FALSE(port.ok()) << text;
    EXPECT_NE(port.status().message().find(want), std::string::npos) << text << ": " << port.status().message();
  }
}

TEST(PortTypeCheck, AMissingTensorNamesBothNodesAndTheTensor) {
  Status s = Build(SourceInto("TypedMaskSinkNode", 8));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("stream 'maps': node 'sink' (TypedMaskSinkNode) input IN needs tensor 'mask' "
                             "(uint8[X, Y]), which node 'source' (TypedSourceNode) output OUT does not send (it "
                             "sends bev, valid)"),
            std::string::npos)
      << s.message();
}

TEST(PortTypeCheck, ADtypeMismatchNamesBothNodesAndTheTensor) {
  Status s = Build(SourceInto("TypedIntSinkNode", 8));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("stream 'maps': tensor 'bev' is compute[8, 4, 5] from node 'source' (TypedSourceNode) "
                             "output OUT, but node 'sink' (TypedIntSinkNode) input IN needs int64[C, 4, 5]: dtype "
                             "float32, not int64"),
            std::string::npos)
      << s.message();
}

TEST(PortTypeCheck, ABoundDimMismatchNamesBothNodesTheTensorAndTheSymbol) {
  const std::string sink_options = "options { [type.googleapis.com/tbp.SplitOptions] { dim: 6 } }";
  Status s = Build(SourceInto("TypedSinkNode", 8, sink_options));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("stream 'maps': tensor 'bev' is compute[8, 4, 5] from node 'source' (TypedSourceNode) "
                             "output OUT, but node 'sink' (TypedSinkNode) input IN needs compute[6, X, Y]: dim 0 "
                             "(C) is 8, not 6"),
            std::string::npos)
      << s.message();
  EXPECT_TRUE(Build(SourceInto("TypedSinkNode", 6, sink_options)).ok());
}

TEST(PortTypeCheck, APassCarriesTheProducersTypesOn) {
  // source -> FaultInjectNode ("...IN") -> sink: the fault node sends what the source sent.
  Status s = Build(R"pb(
    node { name: "source" node: "TypedSourceNode" output_stream: "OUT:maps"
           options { [type.googleapis.com/tbp.SplitOptions] { dim: 8 } } }
    node { name: "delay" node: "FaultInjectNode" input_stream: "IN:maps" output_stream: "OUT:late" }
    node { name: "sink" node: "TypedSinkNode" input_stream: "IN:late"
           options { [type.googleapis.com/tbp.SplitOptions] { dim: 6 } } }
  )pb");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("tensor 'bev' is compute[8, 4, 5] from node 'delay' (FaultInjectNode) output OUT, but "
                             "node 'sink' (TypedSinkNode) input IN needs compute[6, X, Y]"),
            std::string::npos)
      << s.message();
}

TEST(PortTypeCheck, ASymbolTwoInputsSizeDifferentlyIsNamed) {
  Status s = Build(R"pb(
    node { name: "source" node: "TypedSourceNode" output_stream: "OUT:maps" }
    node { name: "fork" node: "TypedForkNode" input_stream: "IN:maps" output_stream: "A:a" output_stream: "B:b" }
    node { name: "pair" node: "TypedPairSinkNode" input_stream: "STATES:a" input_stream: "MAP:b" }
  )pb");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("node 'pair' (TypedPairSinkNode): X is 4 in 'bev' on input STATES but 7 in 'bev' on "
                             "input MAP (from node 'fork' (TypedForkNode))"),
            std::string::npos)
      << s.message();
}

TEST(PortTypeCheck, GenericProducersAndOptionalTensorsAreNotErrors) {
  // SyntheticTensorSource declares nothing: what it sends is checked on each packet instead.
  EXPECT_TRUE(Build(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw" }
    node { name: "sink" node: "TypedMaskSinkNode" input_stream: "IN:raw" }
  )pb")
                  .ok());
  EXPECT_TRUE(Build(SourceInto("OptionalMaskSinkNode", 8)).ok());
}

TEST(PortTypeCheck, EachPacketIsCheckedBeforeProcessAndTheSampleFailsWithTheTensor) {
  RunResult r = RunText(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 2 shape: [3, 2] } } }
    node { name: "pair" node: "TransposedPairSinkNode" input_stream: "A:raw" input_stream: "B:raw" }
  )pb");
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.samples.size(), 2u);
  for (const auto& sample : r.samples) {
    EXPECT_FALSE(sample.done);
    EXPECT_EQ(sample.failed_node, "pair");
    // A gives R = 3 and C = 2, so B's [C, R] must be [2, 3].
    EXPECT_NE(sample.reason.find("input B: tensor 'x' must be float32 [2, 3], got Float [3, 2]"), std::string::npos)
        << sample.reason;
  }
}

TEST(PortTypeCheck, ABatchIsCheckedAfterItsLeadingAxesAndTakesRawLogitsForTheActivatedTensor) {
  // What the trainer runs before each ForwardBatch: the port's dims are a tensor's last dims.
  const NodeContract contract = NodeContract("test")
                                    .TensorInput("STATES", "states: compute[T'+1, C_state, X, Y]")
                                    .TensorInput("MAP", "hdmap: compute[n_map, X, Y]");
  StatusOr<std::vector<PortTensors>> types = ResolveInputTypes("Heads", contract, nullptr);
  ASSERT_TRUE(types.ok()) << types.status();
  (*types)[0].tensors[0].dims[1].size = 32;  // as a binding of C_state would
  using Batch = std::map<std::string, at::Tensor>;
  const at::Tensor states = at::zeros({2, 5, 32, 4, 3});
  EXPECT_TRUE(CheckBatchTensors(contract, *types,
                                {Batch{{"states", states}}, Batch{{"hdmap_logits", at::zeros({2, 2, 4, 3})}}},
                                kExecutorComputeDtype)
                  .ok());
  Status channels = CheckBatchTensors(contract, *types, {Batch{{"states", at::zeros({2, 5, 16, 4, 3})}}, Batch{}},
                                      kExecutorComputeDtype);
  EXPECT_EQ(channels.message(),
            "input STATES: tensor 'states' must be float32 [..., T'+1, 32, X, Y], got Float [2, 5, "
            "16, 4, 3]");
  Status grid = CheckBatchTensors(
      contract, *types, {Batch{{"states", states}}, Batch{{"hdmap", at::zeros({2, 2, 4, 5})}}}, kExecutorComputeDtype);
  EXPECT_EQ(grid.message(), "input MAP: tensor 'hdmap' must be float32 [..., n_map, 4, 3], got Float [2, 2, 4, 5]");
  Status short_rank =
      CheckBatchTensors(contract, *types, {Batch{{"states", at::zeros({32, 4, 3})}}, Batch{}}, kExecutorComputeDtype);
  EXPECT_EQ(short_rank.message(),
            "input STATES: tensor 'states' must be float32 [..., T'+1, 32, X, Y], got Float [32, "
            "4, 3]");
  Status missing = CheckBatchTensors(contract, *types, {Batch{{"states", states}}, Batch{{"map_feat", states}}},
                                     kExecutorComputeDtype);
  EXPECT_EQ(missing.message(), "input MAP has no tensor 'hdmap' (has: map_feat)");
}

}  // namespace
}  // namespace tbp::testing
