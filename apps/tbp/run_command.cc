// `tbp run --graph G [--overlay O]... [--set k=v]... --out DIR [--profile] [--fail-fast]
//  [--dataroot D --version V --split S --checkpoint C] [--param k=v]...`:
// batch-processes the graph's source through the graph and writes the run folder
// (core/run_outputs.h). Exit codes: 0 every sample done; 2 bad command line or config;
// 1 the run failed (a node failed to open, or --fail-fast and a sample failed); 3 the run
// finished but some samples failed (listed in manifest.jsonl).
#include <iostream>

#include "apps/tbp/commands.h"
#include "apps/tbp/progress.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/profiler.h"
#include "core/run_outputs.h"

namespace tbp::app {
namespace {

struct RunArgs {
  GraphSources sources;
  std::string out;
  bool profile = false;
  bool fail_fast = false;
  std::vector<std::string> params;
};

int RunMain(const RunArgs& args) {
  GraphSources sources = args.sources;
  const auto dirs = DefaultPluginDirs();
  sources.plugin_dirs.insert(sources.plugin_dirs.end(), dirs.begin(), dirs.end());
  if (args.profile) sources.sets.push_back("profiler.enabled=true");
  if (args.fail_fast) sources.sets.push_back("executor.on_error=CANCEL");
  auto config = ResolveGraph(sources);
  if (!config.ok()) {
    std::cerr << "tbp run: " << config.status().message() << "\n";
    return 2;
  }
  return ExecuteRun("tbp run", *config, args.sources.graph_path, args.out, args.params);
}

}  // namespace

int ExecuteRun(const std::string& who, const GraphConfig& config, const std::string& graph_path,
               const std::string& out, const std::vector<std::string>& param_args) {
  auto graph = BuildGraph(config);
  if (!graph.ok()) {
    std::cerr << who << ": invalid graph " << graph_path << ":\n" << graph.status().message() << "\n";
    return 2;
  }
  if (Status s = WriteResolvedConfig(out, config); !s.ok()) {
    std::cerr << who << ": " << s.message() << "\n";
    return 2;
  }
  RunParams params;
  params.output_dir = out;
  for (const auto& kv : param_args) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) {
      std::cerr << who << ": --param '" << kv << "': expected key=value\n";
      return 2;
    }
    params.values[kv.substr(0, eq)] = kv.substr(eq + 1);
  }

  Progress progress(who + " " + config.name());
  RunHooks hooks;
  hooks.on_start = [&](int64_t expected) { progress.Start(expected); };
  hooks.on_sample_done = [&](const SampleRecord& r) { progress.Tick(!r.done); };
  RunResult result = RunGraph(*graph, params, hooks);
  progress.Finish();

  if (Status s = WriteRunOutputs(out, result); !s.ok()) {
    std::cerr << who << ": " << s.message() << "\n";
    return 1;
  }
  if (result.profile.node_size() > 0) {
    std::cout << Profiler::FormatTable(result.profile);
    std::cout << "profile: " << out << "/latency.json, " << out << "/latency.txt"
              << (result.trace_json.empty() ? "" : ", " + out + "/profile.json (Chrome trace)") << "\n";
  }
  std::cout << SummarizeRun(result) << "\n";
  std::cout << "threads: " << result.num_threads << " TBB, " << result.intra_op_threads
            << " LibTorch intra-op per body; outputs in " << out << "\n";
  if (!result.status.ok()) {
    std::cerr << who << ": " << result.status.message() << "\n";
    return 1;
  }
  return result.failed_count() > 0 ? 3 : 0;
}


void AddRunCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("run", "Run a graph over its source, writing a run folder");
  static RunArgs args;
  cmd->add_option("--graph", args.sources.graph_path, "Graph config (.pbtxt)")->required();
  cmd->add_option("--overlay", args.sources.overlay_paths, "Overlay configs merged by node name, in order");
  cmd->add_option("--set", args.sources.sets, "Override one field: node.field=value, executor.x=v, profiler.x=v");
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_flag("--profile", args.profile, "Profile per-stage latency (table, latency.json, Chrome trace)");
  cmd->add_flag("--fail-fast", args.fail_fast, "Cancel the run at the first failed sample");
  cmd->add_option("--param", args.params, "Run parameter key=value that nodes may read");
  // Shorthands for the parameters dataset and model nodes read.
  for (const char* key : {"dataroot", "version", "split", "checkpoint"}) {
    cmd->add_option_function<std::string>(
        std::string("--") + key, [key](const std::string& v) { args.params.push_back(std::string(key) + "=" + v); },
        std::string("Same as --param ") + key + "=VALUE");
  }
  cmd->callback([exit_code] { *exit_code = RunMain(args); });
}

}  // namespace tbp::app
