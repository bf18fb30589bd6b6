// Turns the files of a sharded tbp run / eval (core/shard_outputs.h) into those of one
// unsharded run: the manifest (every planned sample, lost shards' samples as failed) and the
// metrics (counts summed, so the values equal the unsharded run's). Used by rank 0 at the end
// of a torchrun job and by `tbp metrics --merge` for shards written by separate jobs.
#pragma once

#include <string>
#include <vector>

#include "core/shard_outputs.h"
#include "core/status.h"

namespace tbp::app {

struct MetricsMerge {
  int shards = 0;
  int64_t scored_samples = 0;
  std::vector<int> missing_shards;  // no metrics.shard-I-of-N.json in any folder
};

// Sums metrics.shard-I-of-N.json of `shard_dirs` into out_dir/metrics.json and metrics.md.
// Fails when no folder has shard metrics, or their N disagree; missing shards are reported
// in the result (and the merged file is still written from the others).
// With `shards` > 0 only files of that many shards count (a torchrun job knows its size;
// files of an earlier run with another N are left alone).
StatusOr<MetricsMerge> MergeShardMetrics(const std::vector<std::string>& shard_dirs, const std::string& out_dir,
                                         int shards = 0);
// Whether any folder holds a metrics.shard-I-of-N.json (a sharded tbp run writes none).
bool HasShardMetrics(const std::vector<std::string>& shard_dirs);

}  // namespace tbp::app
