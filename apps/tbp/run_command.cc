// `tbp run --graph G [--overlay O]... [--set k=v]... --out DIR [--profile] [--fail-fast]
//  [--dataroot D --version V --split S --checkpoint C] [--param k=v]...`:
// batch-processes the graph's source through the graph and writes the run folder
// (core/run_outputs.h). Exit codes: 0 every sample done; 2 bad command line or config;
// 1 the run failed (a node failed to open, or --fail-fast and a sample failed); 3 the run
// finished but some samples failed (listed in manifest.jsonl).
// Sharded (core/shard_outputs.h): under torchrun every rank runs its share of the split's
// scenes into the same --out and rank 0 merges the manifests; `--shard I/N` runs shard I
// alone (merge the folders with `tbp metrics --merge`).
// `--resume`: an earlier run into the same --out (cut off by a signal, a kill or a failure)
// goes on: the scenes whose samples it finished are skipped, the others run (whole, for
// their temporal windows), and manifest.jsonl covers both (core/run_journal.h).
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "apps/tbp/commands.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/progress.h"
#include "core/distributed/distributed.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/profiler.h"
#include "core/run_journal.h"
#include "core/run_outputs.h"

namespace tbp::app {
namespace {

struct RunArgs {
  GraphSources sources;
  std::string out;
  bool profile = false;
  bool fail_fast = false;
  std::vector<std::string> params;
  RankArgs rank_args;
  bool resume = false;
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
  StatusOr<Ranks> ranks = ConnectRanks(args.rank_args);
  if (!ranks.ok()) {
    std::cerr << "tbp run: " << ranks.status().message() << "\n";
    return 2;
  }
  return ExecuteRun(Who("tbp run", *ranks), *config, args.sources.graph_path, args.out, args.params, &*ranks,
                    args.resume);
}

// The sharded-run checks and the run parameter that makes the source keep its share.
Status ShardParams(const GraphConfig& config, const ShardId& shard, RunParams* params) {
  bool shardable = false;
  for (const auto& node : config.node()) shardable = shardable || node.node() == "NuScenesSourceNode";
  TBP_RET_CHECK(shardable,
                "a sharded run needs a NuScenesSourceNode source (it splits the split by scene); this graph has none");
  params->values["shard"] = StrCat() << shard.index << "/" << shard.count;
  return OkStatus();
}

bool HasNuScenesSource(const GraphConfig& config) {
  for (const auto& node : config.node()) {
    if (node.node() == "NuScenesSourceNode") return true;
  }
  return false;
}

// What --resume needs from the folder: the same resolved graph, and what the earlier run
// recorded. Sets the run parameters that make the source skip the finished scenes.
StatusOr<std::vector<SampleRecord>> PrepareResume(const GraphConfig& config, const std::string& out,
                                                  const ShardId& shard, RunParams* params) {
  TBP_RET_CHECK(HasNuScenesSource(config),
                "--resume needs a NuScenesSourceNode source (it skips finished scenes); this graph has none");
  const std::filesystem::path graph_file = std::filesystem::path(out) / "graph.pbtxt";
  std::ifstream in(graph_file);
  TBP_RET_CHECK(in, "--resume: " << out << " holds no earlier run (no graph.pbtxt)");
  std::stringstream earlier_graph;
  earlier_graph << in.rdbuf();
  TBP_ASSIGN_OR_RETURN(const std::string graph, ResolvedConfigText(config));
  TBP_RET_CHECK(earlier_graph.str() == graph, "--resume: " << graph_file.string()
                                                           << " is another graph than this command's (configs, "
                                                              "overlays or --set differ); resume with the same ones");
  TBP_ASSIGN_OR_RETURN(std::vector<SampleRecord> earlier, PreviousRunRecords(out, shard));
  std::string done;
  for (const std::string& token : DoneSamples(earlier)) done += token + "\n";
  params->values[kResumeParam] = "1";
  params->values[kResumeDoneParam] = done;
  return earlier;
}

}  // namespace

int ExecuteRun(const std::string& who, const GraphConfig& config, const std::string& graph_path, const std::string& out,
               const std::vector<std::string>& param_args, const Ranks* ranks, bool resume) {
  const ShardId shard = ranks ? ranks->shard : ShardId{};
  const bool prints = !ranks || ranks->prints();
  // A rank that cannot go on tells the others why and closes its process group, so that they
  // fail now with its message rather than at their timeout.
  auto fail = [&](const std::string& message, int code) {
    std::cerr << who << ": " << message << "\n";
    if (ranks && ranks->launched()) ranks->group->Abort(message);
    return code;
  };
  auto graph = BuildGraph(config);
  if (!graph.ok()) return fail("invalid graph " + graph_path + ":\n" + graph.status().message(), 2);
  RunParams params;
  std::vector<SampleRecord> earlier;  // what the run being resumed recorded
  if (resume) {
    StatusOr<std::vector<SampleRecord>> records = PrepareResume(config, out, shard, &params);
    if (!records.ok()) return fail(records.status().message(), 2);
    earlier = *std::move(records);
  }
  if (Status s = WriteResolvedConfig(out, config); !s.ok()) return fail(s.message(), 2);
  if (!resume) {
    // The records of an earlier run into this folder are not this run's (a journal left by a
    // killed run would otherwise be read by a later --resume).
    std::error_code ignored;
    std::filesystem::remove(std::filesystem::path(out) / ShardedName("manifest.jsonl", shard), ignored);
    std::filesystem::remove(ManifestJournalPath(out, shard), ignored);
  }
  if (shard.sharded()) {
    // This shard's files from an earlier run into the same folder must not be merged.
    std::error_code ignored;
    for (const char* name : {"latency.json", "latency.txt", "profile.json", "metrics.json", "metrics.md"}) {
      std::filesystem::remove(std::filesystem::path(out) / ShardedName(name, shard), ignored);
    }
  }
  params.output_dir = out;
  for (const auto& kv : param_args) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) return fail("--param '" + kv + "': expected key=value", 2);
    params.values[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  if (shard.sharded()) {
    if (Status s = ShardParams(config, shard, &params); !s.ok()) return fail(graph_path + ": " + s.message(), 2);
  }

  StatusOr<std::unique_ptr<ManifestJournal>> journal = ManifestJournal::Start(out, shard);
  if (!journal.ok()) return fail(journal.status().message(), 1);
  bool journal_failed = false;

  std::optional<Progress> progress;
  if (prints) progress.emplace(who + " " + config.name());
  InstallInterruptHandlers();
  RunHooks hooks;
  // Under torchrun a signal may reach one worker only (a scheduler's SIGTERM, a kill): it
  // stops its shard and tells the others through the store, which stop theirs too, instead
  // of running their shards to the end while it waits. Called on the source's thread.
  const bool launched = ranks && ranks->launched();
  const std::shared_ptr<dist::Distributed> group = launched ? ranks->group : nullptr;
  bool stop_announced = false;
  std::optional<dist::Distributed::StopRequest> stopped_by_peer;
  hooks.stop_requested = [&] {
    if (const int signal = InterruptSignal(); signal != 0) {
      if (group && !stop_announced) group->RequestStop(signal);
      stop_announced = true;
      return true;
    }
    if (group && !stopped_by_peer) stopped_by_peer = group->PeerStop();
    return stopped_by_peer.has_value();
  };
  hooks.on_start = [&](int64_t expected) {
    if (progress) progress->Start(expected);
  };
  hooks.on_sample_done = [&](const SampleRecord& r) {
    if (progress) progress->Tick(!r.done);
    if (Status s = (*journal)->Append(r); !s.ok() && !journal_failed) {
      journal_failed = true;  // the manifest is still written at the end
      std::cerr << who << ": " << s.message() << "\n";
    }
  };
  RunResult result = RunGraph(*graph, params, hooks);
  if (progress) progress->Finish();
  const size_t started = result.samples.size() - result.cancelled_count();
  const size_t cancelled = result.cancelled_count();
  if (resume) {
    const size_t now = result.samples.size();
    result.samples = MergeResumedRecords(earlier, result.samples);
    if (prints) {
      std::cout << who << ": resumed " << out << ": " << started << " samples run now, " << result.samples.size() - now
                << " finished earlier were skipped\n";
    }
  }

  if (Status s = WriteRunOutputs(out, result, shard); !s.ok()) return fail(s.message(), 1);
  (*journal)->Remove();
  const std::string latency = ShardedName("latency", shard);
  if (result.profile.node_size() > 0 && prints) {
    std::cout << Profiler::FormatTable(result.profile);
    std::cout << "profile: " << out << "/" << latency << ".json, " << out << "/" << latency << ".txt"
              << (result.trace_json.empty() ? ""
                                            : ", " + out + "/" + ShardedName("profile.json", shard) + " (Chrome trace)")
              << "\n";
  }
  // Every rank names its own failed samples; the summary is rank 0's (or the merge's).
  if (prints || result.failed_count() > 0)
    (prints ? std::cout : std::cerr) << (prints ? "" : who + ": ") << SummarizeRun(result) << "\n";
  if (prints) {
    std::cout << "threads: " << result.num_threads << " TBB, " << result.intra_op_threads
              << " LibTorch intra-op per body; outputs in " << out << "\n";
  }
  int code = 0;
  if (!result.status.ok()) {
    std::cerr << who << ": " << result.status.message() << "\n";
    code = 1;
  } else if (result.failed_count() > 0) {
    code = 3;
  }
  // How a stopped run ended: this rank's own signal, or another rank's (told through the store).
  auto stop_code = [&]() -> int {
    if (InterruptSignal() != 0) return result.interrupted ? 128 + InterruptSignal() : 0;
    return stopped_by_peer ? 128 + (stopped_by_peer->signal == SIGTERM ? SIGTERM : SIGINT) : 0;
  };
  auto report_stop = [&] {
    const std::string why = InterruptSignal() != 0 ? StrCat() << "interrupted by " << InterruptSignalName()
                                                   : StrCat() << "stopped because rank " << stopped_by_peer->rank
                                                              << " was interrupted by "
                                                              << SignalName(stopped_by_peer->signal);
    std::cerr << who << ": " << why << ": the " << started << " samples it had started finished; they and the "
              << cancelled << " it had not started (cancelled) are in " << out << "/"
              << ShardedName("manifest.jsonl", shard) << "; --resume goes on\n";
  };
  // Said before the meeting below: the launcher may end the ranks still running once one exits.
  const bool stopped = stop_code() != 0;
  if (stopped) report_stop();
  // Under torchrun every rank meets here, stopped or not, so that none is left waiting for one
  // that has gone, and rank 0 (which may host the store) leaves last. Rank 0 waits for every
  // rank's files however long the slowest shard takes (no deadline while their heartbeats go
  // on); a lost rank's samples stay accounted for.
  if (launched) {
    if (Status everyone = group->WaitForEveryRank("end of the sharded run"); !everyone.ok()) {
      std::cerr << who << ": " << everyone.message() << "\n";
      code = 1;
    }
    // A rank whose shard ended before another's stop still reports the split as stopped.
    if (!stopped && InterruptSignal() == 0) {
      stopped_by_peer = group->PeerStop(/*fresh=*/true);
      if (stopped_by_peer) report_stop();
    }
  }
  if (const int stop = stop_code(); stop != 0) return stop;
  if (shard.sharded() && !launched) {
    std::cout << who << ": shard " << shard.index << " of " << shard.count << " done; merge the shards' folders with "
              << "`tbp metrics --merge DIR... --out DIR`\n";
    return code;
  }
  if (!launched) return code;
  if (!group->is_main()) return code;
  StatusOr<ManifestMerge> merged = MergeShardManifests({out}, out);
  if (!merged.ok()) {
    std::cerr << who << ": merging the shard manifests: " << merged.status().message() << "\n";
    return 1;
  }
  std::cout << who << ": " << merged->Summary() << "; " << out << "/manifest.jsonl\n";
  if (code == 0 && merged->failed > 0) code = 3;
  return code;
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
  cmd->add_flag("--resume", args.resume,
                "Go on with the run in --out: skip the scenes it finished, run the rest, one manifest for both");
  cmd->add_option("--param", args.params, "Run parameter key=value that nodes may read");
  AddRankOptions(cmd, &args.rank_args, /*with_shard=*/true);
  // Shorthands for the parameters dataset and model nodes read.
  for (const char* key : {"dataroot", "version", "split", "checkpoint"}) {
    cmd->add_option_function<std::string>(
        std::string("--") + key, [key](const std::string& v) { args.params.push_back(std::string(key) + "=" + v); },
        std::string("Same as --param ") + key + "=VALUE");
  }
  cmd->callback([exit_code] { *exit_code = RunMain(args); });
}

}  // namespace tbp::app
