// A node's Process called as the runtime calls it: its input packets first checked against
// the node's port types for its options (core/input_tensor.h, CheckInputTensors), so a node
// under test sees only what a graph lets through, and a bad input fails with the runtime's
// message ("input BEV: tensor 'bev' must be float32 [T+1, 4, X, Y], got Float [3, 5, 6, 5]").
#pragma once

#include <google/protobuf/message.h>

#include <vector>

#include "core/input_tensor.h"
#include "core/node.h"
#include "core/port_type_check.h"

namespace tbp::testing {

inline Status CheckedProcess(Node& node, ProcessContext& ctx, const NodeContract& contract,
                             const google::protobuf::Message* options) {
  TBP_ASSIGN_OR_RETURN(const std::vector<PortTensors> types, ResolveInputTypes(ctx.node_name(), contract, options));
  std::vector<std::vector<PacketPtr>> per_port;
  for (const PacketPtr& packet : ctx.inputs()) per_port.push_back({packet});
  TBP_RETURN_IF_ERROR(CheckInputTensors(contract, types, per_port, kExecutorComputeDtype));
  return node.Process(ctx);
}

}  // namespace tbp::testing
