// The oneTBB flow graph a run executes on, built from a ValidatedGraph:
//   source node        input_node -> limiter_node(max_in_flight) -> dispatch
//   output port        broadcast_node (a stream with any number of consumers)
//   several inputs     join_node<key_matching> on (sequence, part)
//   ordered node       a gate (a fan-out's part 0 becomes the sample's failure, the other
//                      parts end there) -> sequencer_node on sequence -> a serial body
//   node body          function_node with the node's concurrency
// The only source file that uses TBB's flow graph; what a node does with what reaches it is the
// runtime's (FlowBodies, core/graph_runtime.cc).
#pragma once

#include <functional>
#include <memory>

#include "core/emitted_packets.h"
#include "core/flow_edges.h"
#include "core/graph_builder.h"

namespace tbp {

struct FlowBodies {
  // The source's next sample; null stops the source (exhausted, interrupted or cancelled).
  std::function<EmissionPtr()> source;
  // A non-source node's body, for one bundle (one token per input port).
  std::function<void(int node, const EdgeBundle&)> process;
  // A sequencer passes one message per sample, so a fan-out cannot reach an ordered node:
  // its part 0 is replaced by the bundle this returns (the sample's failure), the other
  // parts end at the gate.
  std::function<EdgeBundle(int node, const EdgeBundle&)> fan_out_into_ordered;
};

class FlowWiring {
 public:
  FlowWiring(const ValidatedGraph& graph, int max_in_flight, FlowBodies bodies);
  ~FlowWiring();  // the TBB nodes go before their graph, also after an exception
  FlowWiring(const FlowWiring&) = delete;
  FlowWiring& operator=(const FlowWiring&) = delete;

  // Builds the flow graph, starts the source and waits for every message to be processed.
  // Throws what TBB or a body throws (std::logic_error for a node with over 8 inputs).
  void RunToCompletion();

  // Sends node's packets to the consumers of each of its output ports, ready now.
  void Publish(int node, const PortPackets& ports);

  // A sample finished at every sink: the source may emit one more.
  void ReleaseInFlightSlot();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tbp
