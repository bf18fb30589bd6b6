// Runs a ValidatedGraph on a oneTBB flow graph (docs/engine.md; the mapping of nodes to TBB
// nodes is in core/flow_wiring.h). A sample leaves the limiter's count when every sink has seen
// all of its parts.
// Every sample ends in the result: done, or failed with node and reason.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/graph_builder.h"
#include "core/node.h"
#include "core/status.h"
#include "proto/profile.pb.h"

namespace tbp {

struct SampleRecord {
  int64_t sequence = 0;
  std::string sample_token;
  std::string scene_token;
  bool done = false;
  bool cancelled = false;   // never started: the run stopped before it (an interrupt)
  std::string failed_node;  // empty when done
  std::string reason;
  double latency_ms = 0;
};

struct RunResult {
  // OK unless the run could not start (Open failed) or, under CANCEL, a node failed.
  Status status;
  std::vector<SampleRecord> samples;  // by sequence
  GraphProfile profile;               // filled when profiling is on
  std::string trace_json;             // Chrome trace when profiling with trace on
  int num_threads = 0;
  int intra_op_threads = 0;
  // The source stopped because RunHooks::stop_requested said so; the samples it had emitted
  // finished (done or failed), the ones after them were never started and are in `samples`
  // as cancelled (as far as the source's PendingSamples() names them).
  bool interrupted = false;

  int64_t failed_count() const;     // started and failed
  int64_t cancelled_count() const;  // never started
};

struct RunHooks {
  // Called once after every node opened, with the source's SizeHint (-1 = unknown).
  std::function<void(int64_t expected_samples)> on_start;
  // Called (from any thread, serialized) each time a sample completes at the sinks;
  // samples cancelled or stuck at the end of a run are only in RunResult::samples.
  std::function<void(const SampleRecord&)> on_sample_done;
  // Asked before the source emits each sample; true stops it there (an interrupt: SIGINT).
  // The samples in flight drain through the graph, so each ends done or failed.
  std::function<bool()> stop_requested;
};

RunResult RunGraph(const ValidatedGraph& graph, const RunParams& params, const RunHooks& hooks = {});

}  // namespace tbp
