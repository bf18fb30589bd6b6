// Subcommands of the `tbp` tool. Each Add* function registers its CLI11 subcommand and
// the callback that runs it; a callback's exit code lands in `*exit_code`.
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "apps/tbp/ranks.h"
#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp::app {

void AddListCommand(CLI::App& app, int* exit_code);
void AddRunCommand(CLI::App& app, int* exit_code);
void AddCheckCommand(CLI::App& app, int* exit_code);
void AddGenerateCommand(CLI::App& app, int* exit_code);
void AddLabelsCommand(CLI::App& app, int* exit_code);
void AddInitCheckpointCommand(CLI::App& app, int* exit_code);
void AddMetricsCommand(CLI::App& app, int* exit_code);
void AddVisualizeCommand(CLI::App& app, int* exit_code);
void AddEvalCommand(CLI::App& app, int* exit_code);
void AddTrainCommand(CLI::App& app, int* exit_code);
void AddAblateCommand(CLI::App& app, int* exit_code);
void AddBenchCommand(CLI::App& app, int* exit_code);

// `tbp visualize`'s arguments and body (also run by `tbp eval --visualize`).
struct VisualizeArgs {
  std::string dataroot, version = "v1.0-trainval", split, pred, gt, out;
  int max_samples = 0;
  int cell_pixels = 0;
  double resolution = 0.5;
  double fps = 2.0;
  bool flow_arrows = false;
  bool video = false;
};
int VisualizeMain(const VisualizeArgs& args);

// Builds, runs and writes the run folder of a resolved graph (what `tbp run` does after
// resolving its configs); `who` prefixes messages. Returns the exit code of `tbp run`.
// With `ranks` sharded, this process runs its shard of the split into `out` under shard
// names; under a launcher rank 0 then waits for every rank and merges the manifests.
int ExecuteRun(const std::string& who, const GraphConfig& config, const std::string& graph_path, const std::string& out,
               const std::vector<std::string>& param_args, const Ranks* ranks = nullptr, bool resume = false);

struct EvalOptions {
  bool rigid_warp = false;           // future labels into the present by the rigid warp, not FIERY's
  bool visualize = false;            // also draw out/pictures
  bool print_table = true;           // print metrics.md
  bool resume = false;               // go on with the run in `out` (ExecuteRun's resume)
  bool flow_warp_instances = false;  // future instances: the present's moved by the flow, not FIERY's
};
// What `tbp eval` does after resolving its configs: adds the evaluation nodes to `config`,
// runs it into `out` (params as key=value: dataroot, version, split, checkpoint) and, when
// asked, draws the pictures. Returns the exit code of `tbp eval`.
// Sharded as ExecuteRun; under a launcher rank 0 also sums the shards' metrics into
// metrics.json (equal to the unsharded run's).
int ExecuteEval(const std::string& who, GraphConfig config, const std::string& graph_path, const std::string& out,
                const std::vector<std::string>& params, const EvalOptions& options, const Ranks* ranks = nullptr);

// The value of --future-instances (tbp eval, tbp metrics): "per-frame", FIERY's decoding
// (false), or "flow-warp" (true); anything else an error naming both choices.
StatusOr<bool> ParseFlowWarp(const std::string& future_instances);

// `tbp metrics --pred P --gt G --out OUT [--resolution R] [--future-instances flow-warp]` in
// process: tbp ablate re-scores each run's raw heads with it. quiet: errors only. Returns the
// command's exit code.
struct MetricsRequest {
  std::string pred, gt, out;
  double resolution = 0.5;
  bool flow_warp = false;
  bool quiet = false;
};
int ExecuteMetrics(const MetricsRequest& request);

}  // namespace tbp::app
