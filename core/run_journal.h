// What a batch run has finished, kept so that `tbp run --resume` / `tbp eval --resume` can
// skip it (docs/engine.md, "Resuming a run").
//
//   manifest.partial.jsonl  manifest.jsonl's lines, appended and flushed as each sample
//                           completes at the sinks, so that a run ended by SIGKILL or a
//                           power cut still leaves a record of what finished (a last line
//                           cut short is ignored). Removed once manifest.jsonl is written.
//
// Resuming works by scene: the temporal window of a sample holds the frames before it, so a
// scene with any sample not done is run again from its first sample (its done samples are
// rewritten with the same values), and a scene whose every sample is done is skipped.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include "core/graph_runtime.h"
#include "core/shard_outputs.h"
#include "core/status.h"

namespace tbp {

// Run parameters of a resumed run (RunParams::values): "resume" = "1" tells sinks that keep
// per-sample state (MetricsNode) to load it; "resume_done" lists the done sample tokens, one
// per line, for the source to skip their scenes.
inline constexpr const char* kResumeParam = "resume";
inline constexpr const char* kResumeDoneParam = "resume_done";

// Appends manifest lines to `<dir>/manifest.partial.jsonl` (its sharded name under shards).
class ManifestJournal {
 public:
  // Starts an empty journal, replacing any earlier one.
  static StatusOr<std::unique_ptr<ManifestJournal>> Start(const std::string& dir, const ShardId& shard);
  ~ManifestJournal();

  // One line, flushed to the file before it returns.
  Status Append(const SampleRecord& record);
  // Removes the journal (after manifest.jsonl holds the same records).
  void Remove();

  const std::string& path() const { return path_; }

 private:
  explicit ManifestJournal(std::string path, std::FILE* file) : path_(std::move(path)), file_(file) {}
  std::string path_;
  std::FILE* file_;
};

// The journal's file name in `dir`.
std::string ManifestJournalPath(const std::string& dir, const ShardId& shard);

// One manifest line as JSON text (the layout of core/run_outputs.h), without a newline.
std::string ManifestLine(const SampleRecord& record);

// The records of a manifest file. With `journal` a last line cut short (no newline, not
// JSON) is dropped; any other line that is not a manifest line is an error naming file:line.
StatusOr<std::vector<SampleRecord>> ReadManifest(const std::string& path, bool journal);

// What an earlier run into `dir` recorded: manifest.jsonl, then the journal's records (in
// their run's source order, by sequence) over them: a sample's later record wins. Empty
// when the folder holds neither.
StatusOr<std::vector<SampleRecord>> PreviousRunRecords(const std::string& dir, const ShardId& shard);

// The sample tokens recorded as done.
std::unordered_set<std::string> DoneSamples(const std::vector<SampleRecord>& records);

// The manifest of a resumed run: the earlier records in their order, each replaced by this
// run's record of the same sample, then this run's other records; sequences renumbered
// from 0, so the manifest stays in source order.
std::vector<SampleRecord> MergeResumedRecords(const std::vector<SampleRecord>& earlier,
                                              const std::vector<SampleRecord>& now);

}  // namespace tbp
