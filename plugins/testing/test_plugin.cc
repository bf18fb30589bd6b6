// A real plugin for the loader tests and the demo: registers a node type with options of
// its own proto type, and a "TensorOp" implementation.
//
// PluginOffsetNode  TENSOR -> TENSOR  adds `offset` (tbp.testing.OffsetOptions) to every tensor
// TensorOp "square" x * x
#include <ATen/ATen.h>

#include "core/node.h"
#include "core/plugin_api.h"
#include "stages/demo/tensor_op.h"
#include "testing/test_plugin_options.pb.h"

namespace tbp::plugins {
namespace {

class PluginOffsetNode final : public Node {
 public:
  static NodeContract Contract() {
    return NodeContract("Adds a constant to every tensor (test plugin).")
        .Input("TENSOR", kTensorsType)
        .Output("TENSOR", kTensorsType)
        .Options<testing::OffsetOptions>()
        .Unlimited();
  }
  Status Open(OpenContext& ctx) override {
    offset_ = ctx.Options<testing::OffsetOptions>().offset();
    return OkStatus();
  }
  Status Process(ProcessContext& ctx) override {
    Packet out = ctx.NewPacket();
    for (const NamedTensor& t : ctx.Input("TENSOR").tensors) out.Add(NamedTensor{t.spec, t.tensor + offset_});
    return ctx.Emit("TENSOR", std::move(out));
  }

 private:
  double offset_ = 0;
};

class SquareOp final : public stages::TensorOp {
 public:
  at::Tensor Apply(const at::Tensor& x) const override { return x * x; }
};

}  // namespace
}  // namespace tbp::plugins

TBP_PLUGIN_ENTRY(registrar) {
  using namespace tbp;
  registrar.AddNode({"PluginOffsetNode", &plugins::PluginOffsetNode::Contract,
                     [] { return std::make_unique<plugins::PluginOffsetNode>(); }, ""});
  registrar.AddImplementation({stages::kTensorOpInterface, "square", "x * x (test plugin)", nullptr,
                               [] { return std::make_unique<plugins::SquareOp>(); }, ""});
}
