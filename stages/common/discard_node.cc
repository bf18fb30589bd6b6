#include "stages/common/discard_node.h"

#include "core/registry.h"

namespace tbp::stages {

NodeContract DiscardNode::Contract() {
  return NodeContract("Drops every packet (a sink for benchmarks and dry runs).").Input(kIn, kAnyType).Unlimited();
}

Status DiscardNode::Process(ProcessContext&) { return OkStatus(); }

TBP_REGISTER_NODE(DiscardNode);

}  // namespace tbp::stages
