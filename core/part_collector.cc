#include "core/part_collector.h"

#include <algorithm>

namespace tbp {

std::optional<std::vector<EdgeBundle>> PartCollector::Add(const EdgeBundle& bundle) {
  const PacketMeta& meta = bundle[0].packet->meta;
  const int n = std::max(1, meta.num_parts());
  std::lock_guard<std::mutex> lock(mutex_);
  auto& parts = pending_[meta.sequence()];
  if (parts.empty()) parts.resize(n);
  const int part = std::clamp(meta.part(), 0, n - 1);
  parts[part] = bundle;
  if (++counts_[meta.sequence()] < n) return std::nullopt;
  std::vector<EdgeBundle> all = std::move(parts);
  pending_.erase(meta.sequence());
  counts_.erase(meta.sequence());
  return all;
}

}  // namespace tbp
