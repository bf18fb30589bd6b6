// FaultInjectNode: passes packets through unchanged, optionally after a random delay, and
// fails one chosen sample, for testing cancellation, ordering and failure accounting
// (GStreamer identity's error-after / sleep knobs).
//
//   Inputs   IN   Tensors
//   Outputs  OUT  Tensors   the input packet itself (no copy)
//   Options  FaultInjectOptions (fail_on_sequence, message, max_delay_us, seed,
//            throw_exception)
//   Concurrency: unlimited.
// Example:
//   node { name: "fault" node: "FaultInjectNode" input_stream: "IN:a" output_stream: "OUT:b"
//          options { [type.googleapis.com/tbp.FaultInjectOptions] { fail_on_sequence: 3 } } }
#pragma once

#include "core/node.h"
#include "stages/demo/demo_options.pb.h"

namespace tbp::stages {

class FaultInjectNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kIn = "IN";
  static constexpr const char* kOut = "OUT";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  FaultInjectOptions options_;
};

}  // namespace tbp::stages
