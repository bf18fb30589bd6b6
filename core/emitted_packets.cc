#include "core/emitted_packets.h"

#include <algorithm>
#include <memory>
#include <string>

#include "core/torch_guard.h"

namespace tbp {

Status StampEmitted(const NodeContract& contract, const PacketMeta& meta, PortPackets* ports) {
  for (size_t p = 0; p < ports->size(); ++p) {
    auto& packets = (*ports)[p];
    if (packets.empty()) {
      return InternalError("emitted no packet on output " + contract.outputs()[p].tag);
    }
    const int n = static_cast<int>(packets.size());
    if (n > 1 && meta.num_parts() > 1) {
      return FailedPreconditionError("fan-out of " + std::to_string(n) + " on output " + contract.outputs()[p].tag +
                                     " inside an existing fan-out (nested fan-outs are not supported)");
    }
    for (int k = 0; k < n; ++k) {
      const int part = n > 1 ? k : meta.part();
      const int num_parts = n > 1 ? n : meta.num_parts();
      const PacketMeta& m = packets[k]->meta;
      if (m.sequence() == meta.sequence() && m.part() == part && m.num_parts() == num_parts &&
          m.ingest_ns() == meta.ingest_ns()) {
        continue;
      }
      auto copy = std::make_shared<Packet>(*packets[k]);  // shallow: tensors are shared
      copy->meta.set_sequence(meta.sequence());
      copy->meta.set_ingest_ns(meta.ingest_ns());
      copy->meta.set_part(part);
      copy->meta.set_num_parts(num_parts);
      packets[k] = std::move(copy);
    }
  }
  return OkStatus();
}

void PromoteReducedFloats(PortPackets* ports) {
  const auto reduced = [](const NamedTensor& t) { return IsReducedFloat(t.tensor); };
  for (std::vector<PacketPtr>& packets : *ports) {
    for (PacketPtr& packet : packets) {
      if (std::none_of(packet->tensors.begin(), packet->tensors.end(), reduced)) continue;
      auto copy = std::make_shared<Packet>(*packet);
      for (NamedTensor& t : copy->tensors) t.tensor = Float32IfReduced(t.tensor);
      packet = std::move(copy);
    }
  }
}

PortPackets FailurePackets(size_t num_outputs, const PacketMeta& meta, const PacketFailure& failure) {
  auto shared = std::make_shared<const PacketFailure>(failure);
  PortPackets out(num_outputs);
  for (auto& port : out) {
    auto p = std::make_shared<Packet>();
    p->meta = meta;
    p->failure = shared;
    port.push_back(std::move(p));
  }
  return out;
}

}  // namespace tbp
