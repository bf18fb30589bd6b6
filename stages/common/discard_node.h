// DiscardNode: a sink that drops its packets; ends a branch in benchmarks and dry runs.
//
//   Inputs   IN  Any  packets of any type
//   Concurrency: unlimited.
// Example:
//   node { name: "discard" node: "DiscardNode" input_stream: "IN:result" }
#pragma once

#include "core/node.h"

namespace tbp::stages {

class DiscardNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kIn = "IN";

  static NodeContract Contract();
  Status Process(ProcessContext& ctx) override;
};

}  // namespace tbp::stages
