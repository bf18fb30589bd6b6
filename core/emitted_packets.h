// What a node's outputs become on their way downstream: the packets it emitted, stamped with
// the sample's sequence, ingest time and part numbers (a node may emit several packets on a
// port, a fan-out), or, for a sample that failed, one failure packet per output port that
// carries the first failure to the sinks so the sample ends with its node and reason.
#pragma once

#include <vector>

#include "core/contract.h"
#include "core/packet.h"
#include "core/status.h"

namespace tbp {

using PortPackets = std::vector<std::vector<PacketPtr>>;  // per output port

// Checks every output port got a packet (and no fan-out inside a fan-out), and stamps each
// packet with meta's sequence and ingest time and its part numbers. A packet already stamped
// so is kept; any other is replaced by a shallow copy (its tensors are shared).
Status StampEmitted(const NodeContract& contract, const PacketMeta& meta, PortPackets* ports);

// Under reduced precision (executor.precision BF16, autocast): every bfloat16 or float16 tensor a
// node emitted, back in float32, so that what crosses an edge has the graph's compute dtype and
// the heads' outputs, the sinks and the files stay float32 (a packet without one is kept).
void PromoteReducedFloats(PortPackets* ports);

// One packet on each of num_outputs ports that carries `failure` for the sample `meta`.
PortPackets FailurePackets(size_t num_outputs, const PacketMeta& meta, const PacketFailure& failure);

}  // namespace tbp
