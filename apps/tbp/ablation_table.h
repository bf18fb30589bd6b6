// The rows of `tbp ablate`'s table, from the files each training run leaves in its folder:
// one record per (variant, seed) run, then per variant the mean over its finished seeds with
// every seed's value beside it, in the layout of the paper's Tables 1 and 3.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace tbp::app {

// One run's record from its folder: the metrics.json of its eval folder (IoU, VPQ, VRQ, VSQ and HD-map IoU at
// both ranges, and "present_iou", the IoU of the present frame alone) and train_log.jsonl
// (steps, the last loss, and "train_seconds": step plus data-wait time summed over every
// logged step, so a run resumed after an interruption counts what it really trained), and
// "iou_flow_warp" / "vpq_flow_warp" from <run>/eval/flow_warp/metrics.json where it exists (the
// heads re-scored with flow-warped future instances).
// `exit_code` is the run's: 0 means trained and evaluated.
nlohmann::json RunRecord(const std::string& run_dir, long long seed, int exit_code);

// One variant's row: `runs` (RunRecords, in seed order) kept under "seeds", and at the top
// the mean over the runs whose exit code is 0 of every metric above, "seeds_done" and
// "steps" (the first finished run's). `identity` (variant, overlay, bev, temporal) is copied.
nlohmann::json VariantRow(const nlohmann::json& identity, const nlohmann::json& runs);

// The Markdown table of VariantRows: x100 values, "mean (seed a, seed b, ...)" when a variant
// has more than one seed, and a note on each variant with a failed or unfinished seed.
std::string AblationMarkdown(const nlohmann::json& rows, const std::string& val_split);

}  // namespace tbp::app
