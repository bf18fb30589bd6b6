#include "core/sample_completion.h"

#include <algorithm>

#include "core/profiler.h"

namespace tbp {

void SampleCompletion::Register(int64_t sequence, const PacketMeta& meta, int64_t ingest_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  State& s = in_flight_[sequence];
  s.record.sequence = sequence;
  s.record.sample_token = meta.sample_token();
  s.record.scene_token = meta.scene_token();
  s.ingest_ns = ingest_ns;
  s.parts_seen.assign(num_sinks_, 0);
}

std::optional<SampleRecord> SampleCompletion::Arrive(int64_t sequence, int sink, int num_parts,
                                                     const PacketFailure* failure) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = in_flight_.find(sequence);
  if (it == in_flight_.end()) return std::nullopt;
  State& s = it->second;
  if (failure && s.record.failed_node.empty() && s.record.reason.empty()) {
    s.record.failed_node = failure->node;
    s.record.reason = failure->reason;
  }
  if (++s.parts_seen[sink] == std::max(1, num_parts)) ++s.sinks_done;
  if (s.sinks_done < num_sinks_) return std::nullopt;
  SampleRecord record = s.record;
  record.done = record.reason.empty();
  record.latency_ms = (SteadyNowNs() - s.ingest_ns) / 1e6;
  in_flight_.erase(it);
  finished_.push_back(record);
  return record;
}

int64_t SampleCompletion::AbandonInFlight(const std::string& node, const std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t count = static_cast<int64_t>(in_flight_.size());
  for (auto& [seq, s] : in_flight_) {
    SampleRecord r = s.record;
    r.done = false;
    if (r.reason.empty()) {
      r.failed_node = node;
      r.reason = reason;
    }
    finished_.push_back(r);
  }
  in_flight_.clear();
  return count;
}

std::vector<SampleRecord> SampleCompletion::Finished() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<SampleRecord> out = finished_;
  std::sort(out.begin(), out.end(),
            [](const SampleRecord& a, const SampleRecord& b) { return a.sequence < b.sequence; });
  return out;
}

}  // namespace tbp
