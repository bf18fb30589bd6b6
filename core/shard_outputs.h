// The files of a sharded batch run (tbp run / eval under torchrun, or --shard I/N): every
// shard writes into the same run folder under names that carry the shard, and a merge turns
// them into the files of one unsharded run.
//
//   <name>.shard-I-of-N.<ext>   what shard I writes instead of <name>.<ext>: manifest.jsonl,
//                               latency.json/txt, profile.json, metrics.json/md
//   shard_plan.json             the whole split's samples and the shard each belongs to,
//                               {"shards": N, "samples": [{"sample_token", "scene_token",
//                               "shard"}, ...]} in split order; written by every shard's
//                               source (same content), so a merge knows what a lost shard owed
//   manifest.jsonl              the merge: one line per planned sample in split order, the
//                               shard's line where it reported one ("shard" added), else
//                               status "failed" with node "" and the reason it is missing
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace tbp {

struct ShardId {
  int index = 0;
  int count = 1;
  bool sharded() const { return count > 1; }
};

// "manifest.jsonl" -> "manifest.shard-1-of-4.jsonl"; the name itself when not sharded.
std::string ShardedName(const std::string& name, const ShardId& shard);

struct PlannedSample {
  std::string sample_token, scene_token;
  int shard = 0;
};
Status WriteShardPlan(const std::string& dir, int shards, const std::vector<PlannedSample>& samples);

struct ManifestMerge {
  int shards = 0;
  int64_t samples = 0, done = 0, failed = 0, missing = 0;  // missing: counted in failed too
  std::vector<int> shards_without_manifest;
  std::string Summary() const;  // "12 samples: 10 done, 2 failed (2 of them never reported: shard 1 wrote no manifest)"
};

// Merges the shard manifests found in `shard_dirs` (one folder for a torchrun job, several
// for separate jobs) by the shard plan (read from the first folder that has one) into
// `out_dir`/manifest.jsonl. Fails when no folder has a plan, or the folders' plans differ.
StatusOr<ManifestMerge> MergeShardManifests(const std::vector<std::string>& shard_dirs, const std::string& out_dir);

// Writes `text` to a temporary name unique to this process (host, pid, a random draw), then
// renames it over `path`: readers never see half a file, and ranks writing the same file
// (the shard plan, the resolved config: same content) never collide.
Status WriteFileAtomically(const std::string& path, const std::string& text);

}  // namespace tbp
