// A deliberately broken plugin: registers a node type under a name the host already has.
#include "core/node.h"
#include "core/plugin_api.h"

namespace {
class ImpostorNode final : public tbp::Node {
 public:
  static tbp::NodeContract Contract() { return tbp::NodeContract().Input("TENSOR", tbp::kTensorsType); }
  tbp::Status Process(tbp::ProcessContext&) override { return tbp::OkStatus(); }
};
}  // namespace

TBP_PLUGIN_ENTRY(registrar) {
  registrar.AddNode({"GatherNode", &ImpostorNode::Contract, [] { return std::make_unique<ImpostorNode>(); }, ""});
}
