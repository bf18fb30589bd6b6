// Which samples have finished: a sample is finished when every sink has seen all of its parts
// (a fan-out reaches a sink as several parts). The runtime registers each sample the source
// emits and reports each arrival at a sink; the first failure a sample carries becomes its
// record's node and reason. Thread-safe: sinks arrive from any worker.
#pragma once

#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "core/graph_runtime.h"
#include "core/packet.h"

namespace tbp {

class SampleCompletion {
 public:
  explicit SampleCompletion(int num_sinks) : num_sinks_(num_sinks) {}

  void Register(int64_t sequence, const PacketMeta& meta, int64_t ingest_ns);

  // Returns the finished record when this arrival completes the sample. failure: what the
  // arriving part carries (null when it succeeded).
  std::optional<SampleRecord> Arrive(int64_t sequence, int sink, int num_parts, const PacketFailure* failure);

  // Ends every sample still in flight as failed (with `node` and `reason` unless it already
  // carries a failure). Returns how many there were.
  int64_t AbandonInFlight(const std::string& node, const std::string& reason);

  // Every finished or abandoned sample, by sequence.
  std::vector<SampleRecord> Finished();

 private:
  struct State {
    SampleRecord record;
    int64_t ingest_ns = 0;
    std::vector<int> parts_seen;  // per sink
    int sinks_done = 0;
  };
  const int num_sinks_;
  std::mutex mutex_;
  std::map<int64_t, State> in_flight_;
  std::vector<SampleRecord> finished_;
};

}  // namespace tbp
