#include "stages/demo/fault_inject_node.h"

#include <chrono>
#include <random>
#include <stdexcept>
#include <thread>

#include "core/registry.h"

namespace tbp::stages {

NodeContract FaultInjectNode::Contract() {
  return NodeContract("Passes packets through; can delay them randomly and fail one sample.")
      .TensorInput(kIn, "")
      .TensorOutput(kOut, "...IN", "the input packets, unchanged")
      .Options<FaultInjectOptions>()
      .Unlimited();
}

Status FaultInjectNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<FaultInjectOptions>();
  return OkStatus();
}

Status FaultInjectNode::Process(ProcessContext& ctx) {
  const int64_t sequence = ctx.meta().sequence();
  if (options_.max_delay_us() > 0) {
    // Seeded per (seed, sequence, part): the same delays in every run, any thread order.
    std::mt19937_64 rng(options_.seed() * 1000003 + sequence * 64 + ctx.meta().part());
    std::uniform_int_distribution<int64_t> delay(0, options_.max_delay_us());
    std::this_thread::sleep_for(std::chrono::microseconds(delay(rng)));
  }
  if (sequence == options_.fail_on_sequence()) {
    if (options_.throw_exception()) throw std::runtime_error(options_.message());
    return InternalError(options_.message());
  }
  return ctx.Emit(kOut, ctx.InputPtr(kIn));
}

}  // namespace tbp::stages
