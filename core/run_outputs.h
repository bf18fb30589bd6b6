// The folder every run writes (docs/engine.md):
//   graph.pbtxt     the resolved config (base + overlays + --set, plugin paths resolved)
//   manifest.jsonl  one JSON object per sample, in source order:
//                   {"sequence", "sample_token", "scene_token", "status": "done"|"failed"|
//                    "cancelled" (never started: the run was interrupted), "node", "reason",
//                    "latency_ms"}
//   manifest.partial.jsonl  the same lines while the run goes on (core/run_journal.h)
//   latency.json    tbp.GraphProfile as JSON        (when profiling)
//   latency.txt     the per-stage table              (when profiling)
//   profile.json    Chrome trace, opens in Perfetto  (when profiling with trace on)
#pragma once

#include <string>

#include "core/graph_runtime.h"
#include "core/shard_outputs.h"
#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp {

// graph.pbtxt's text: a header comment and the config with its options expanded.
StatusOr<std::string> ResolvedConfigText(const GraphConfig& config);

// Whether `earlier_text`, the graph.pbtxt of an earlier run, holds the resolved graph `config`
// (what --resume asks). The text is compared as written and, when that differs, as parsed and
// printed again, so a run folder whose graph names node types under their old field (`node:`)
// still matches.
StatusOr<bool> IsResolvedConfig(const std::string& earlier_text, const GraphConfig& config);
Status WriteResolvedConfig(const std::string& dir, const GraphConfig& config);
// A shard writes its files under ShardedName (core/shard_outputs.h).
Status WriteRunOutputs(const std::string& dir, const RunResult& result, const ShardId& shard = {});

// "12 samples: 11 done, 1 failed" plus the first failures, for the terminal.
std::string SummarizeRun(const RunResult& result, int max_failures_listed = 5);

}  // namespace tbp
