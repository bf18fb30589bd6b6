// MetricsNode: the evaluation sink: accumulates IoU / VPQ counts over the run and writes
// metrics.json and metrics.md when the run closes (for `tbp eval`).
//
//   Inputs   PRED  Tensors  instance int32 [F, X, Y] and segmentation_argmax uint8 [F, X, Y]
//                           (PostprocessNode)
//            GT    Tensors  gt_instance int32 [F, X, Y], gt_segmentation uint8 [F, X, Y]
//                           (LabelsNode); a packet without them = a sample not scored
//   Output   none (a sink)
//   Files    <out>/metrics.json: eval/metrics/bev_metrics.h's schema ({"iou": {"short", "long"}, "vpq",
//            "vrq", "vsq", "num_samples", "counts"}) plus "not_scored": [{sample_token,
//            reason}]; <out>/metrics.md: the paper-layout table;
//            <out>/metric_counts.jsonl: each sample's counts (or why it was not scored) as it
//            is scored, {"sample_token", "counts"} or {"sample_token", "not_scored"}, flushed
//            per line. A resumed run (run parameter resume=1, core/run_journal.h) starts from
//            the counts in it, so the samples it skips are still in metrics.json.
//   Options  MetricsNodeOptions (resolution, short-range side, file name).
//   Shards   with the run parameter shard=I/N the files are metrics.shard-I-of-N.json/.md
//            (core/shard_outputs.h); their counts add up to the unsharded run's.
//   Concurrency: serial (one accumulator; scoring a sample is cheap next to the model).
#pragma once

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "core/node.h"
#include "core/shard_outputs.h"
#include "eval/metrics/bev_metrics.h"
#include "stages/labels/labels_options.pb.h"
#include "stages/metrics/metrics_options.pb.h"

namespace tbp::stages {

class MetricsNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kPred = "PRED";
  static constexpr const char* kGt = "GT";

  ~MetricsNode() override {
    if (journal_ != nullptr) std::fclose(journal_);
  }
  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  Status Close(CloseContext& ctx) override;

 private:
  MetricsNodeOptions options_;
  std::string out_dir_;
  ShardId shard_;
  // Per sample token. Summed in token order at Close (as `tbp metrics` sums), so that the
  // floating-point sums do not depend on the order in which samples arrive.
  std::map<std::string, eval::MetricCounts> counts_;
  std::map<std::string, std::string> not_scored_;  // token -> reason
  std::FILE* journal_ = nullptr;                   // metric_counts.jsonl
  std::string journal_path_;

  Status LoadJournal();
  Status Record(const std::string& token, const eval::MetricCounts* counts, const std::string& not_scored_reason);
};

}  // namespace tbp::stages
