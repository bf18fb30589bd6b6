// Gathering a fan-out back into one sample, for a node whose contract GatherParts(): the
// bundles of a sample's parts are held until the last one arrives, then handed over together
// in part order. Thread-safe: parts arrive from any worker.
#pragma once

#include <map>
#include <mutex>
#include <optional>
#include <vector>

#include "core/flow_edges.h"

namespace tbp {

class PartCollector {
 public:
  // Returns all bundles of the sample once its last part arrived, else nothing.
  std::optional<std::vector<EdgeBundle>> Add(const EdgeBundle& bundle);

 private:
  std::mutex mutex_;
  std::map<int64_t, std::vector<EdgeBundle>> pending_;
  std::map<int64_t, int> counts_;
};

}  // namespace tbp
