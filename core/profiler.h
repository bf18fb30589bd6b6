// Per-stage latency: what `--profile` (or `profiler { enabled: true }`) measures.
//
// Per node: service time (inside Process) and queue wait (inputs ready -> body start),
// each as count / mean / p50 / p90 / p99, and the node's share of wall time; per sample:
// end-to-end latency from the source's emission to the last sink. Optionally every body
// invocation as a Chrome-trace complete event (one per invocation, thread names included).
// Recording is a mutex-guarded append; the profiler costs nothing when disabled.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "core/status.h"
#include "proto/profile.pb.h"

namespace tbp {

int64_t SteadyNowNs();

class Profiler {
 public:
  Profiler(bool enabled, bool trace, std::vector<std::string> node_names, std::vector<std::string> node_types);

  bool enabled() const { return enabled_; }

  // One body invocation of node `node`: [start_ns, end_ns), inputs ready at ready_ns.
  void RecordProcess(int node, int64_t start_ns, int64_t end_ns, int64_t ready_ns, int64_t sequence,
                     const std::string& sample_token);
  void RecordOpen(int node, int64_t duration_ns);
  void RecordClose(int node, int64_t duration_ns);
  void RecordSampleLatency(int64_t latency_ns);

  // Call once when the run ends.
  void SetRunSpan(int64_t start_ns, int64_t end_ns) {
    run_start_ns_ = start_ns;
    run_end_ns_ = end_ns;
  }

  GraphProfile Summarize() const;
  // Chrome trace event format, object form: {"traceEvents": [...], "displayTimeUnit": "ms"}.
  std::string TraceJson() const;

  // The per-stage table, for the terminal and latency.txt.
  static std::string FormatTable(const GraphProfile& profile);

 private:
  struct Event {
    int node;
    int tid;
    int64_t start_ns, end_ns;
    int64_t sequence;
    std::string sample_token;
  };
  struct NodeSamples {
    std::vector<double> service_us, wait_us;
    double open_us = 0, close_us = 0;
  };

  bool enabled_;
  bool trace_;
  std::vector<std::string> names_, types_;
  mutable std::mutex mutex_;
  std::vector<NodeSamples> nodes_;
  std::vector<double> e2e_us_;
  std::vector<Event> events_;
  std::vector<std::string> thread_names_;  // index = tid
  int64_t run_start_ns_ = 0, run_end_ns_ = 0;
};

// Small per-thread id (0, 1, 2, ...) for trace events; the thread's name is recorded once.
int CurrentThreadTraceId();
const char* CurrentThreadTraceName();

DurationStats ComputeStats(std::vector<double> values_us);

}  // namespace tbp
