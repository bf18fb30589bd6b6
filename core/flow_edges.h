// What the runtime's flow graph carries between nodes (core/flow_wiring.cc builds and wires the
// graph, core/graph_runtime.cc supplies the node bodies): a shared packet stamped with when it
// became available, one per input port of the receiving node, and what a source emits for one
// sample.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/packet.h"

namespace tbp {

// One packet on one edge. ready_ns: when its producer published it, so a node's queueing
// time (ready to start) is measured from its last-arriving input.
struct EdgeToken {
  PacketPtr packet;
  int64_t ready_ns = 0;
};
using EdgeBundle = std::vector<EdgeToken>;  // one token per input port, in contract order

// The packets a source emitted for one sample, per output port.
struct Emission {
  std::vector<std::vector<PacketPtr>> ports;
};
using EmissionPtr = std::shared_ptr<Emission>;

// The key a join matches its inputs on: the sample (sequence) and, in a fan-out, the part.
struct JoinKey {
  uint64_t operator()(const EdgeToken& t) const {
    return (static_cast<uint64_t>(t.packet->meta.sequence()) << 20) | static_cast<uint32_t>(t.packet->meta.part());
  }
};

}  // namespace tbp
