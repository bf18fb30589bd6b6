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
#include "apps/tbp/graph_flags.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/progress.h"
#include "core/distributed/distributed.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/node_lookup.h"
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
  GraphSources sources = WithDefaultPluginDirs(args.sources);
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
  TBP_RET_CHECK(HasNodeOfType(config, "NuScenesSourceNode"),
                "a sharded run needs a NuScenesSourceNode source (it splits the split by scene); this graph has none");
  params->values["shard"] = StrCat() << shard.index << "/" << shard.count;
  return OkStatus();
}

// What --resume needs from the folder: the same resolved graph, and what the earlier run
// recorded. Sets the run parameters that make the source skip the finished scenes.
StatusOr<std::vector<SampleRecord>> PrepareResume(const GraphConfig& config, const std::string& out,
                                                  const ShardId& shard, RunParams* params) {
  TBP_RET_CHECK(HasNodeOfType(config, "NuScenesSourceNode"),
                "--resume needs a NuScenesSourceNode source (it skips finished scenes); this graph has none");
  const std::filesystem::path graph_file = std::filesystem::path(out) / "graph.pbtxt";
  std::ifstream in(graph_file);
  TBP_RET_CHECK(in, "--resume: " << out << " holds no earlier run (no graph.pbtxt)");
  std::stringstream earlier_graph;
  earlier_graph << in.rdbuf();
  TBP_ASSIGN_OR_RETURN(const bool same_graph, IsResolvedConfig(earlier_graph.str(), config));
  TBP_RET_CHECK(same_graph, "--resume: " << graph_file.string()
                                         << " is another graph than this command's (configs, "
                                            "overlays or --set differ); resume with the same ones");
  TBP_ASSIGN_OR_RETURN(std::vector<SampleRecord> earlier, PreviousRunRecords(out, shard));
  std::string done;
  for (const std::string& token : DoneSamples(earlier)) done += token + "\n";
  params->values[kResumeParam] = "1";
  params->values[kResumeDoneParam] = done;
  return earlier;
}

// What the steps of one ExecuteRun share.
struct RunSession {
  const std::string& who;
  const GraphConfig& config;
  const std::string& graph_path;
  const std::string& out;
  bool resume;
  ShardId shard;
  bool prints;                               // this process logs: rank 0, or the only one
  bool launched;                             // under torchrun
  std::shared_ptr<dist::Distributed> group;  // the launcher's ranks; null unless launched
};

// How the run was stopped early: by this rank's signal (announced to the others), or by
// another rank's, told through the store.
struct StopState {
  bool announced = false;
  std::optional<dist::Distributed::StopRequest> by_peer;
};

// The samples this run started and those it never started, for the stop report.
struct SampleTally {
  size_t started = 0;
  size_t cancelled = 0;
};

// A rank that cannot go on tells the others why and closes its process group, so that they
// fail now with its message rather than at their timeout.
int Fail(const RunSession& run, const std::string& message, int code) {
  std::cerr << run.who << ": " << message << "\n";
  if (run.group) run.group->Abort(message);
  return code;
}

// Readies --out and the run parameters before any sample runs: the resumed run's records
// (into `earlier`), the resolved config, no stale records or shard files, --param and the
// shard. An error here is a refused command (exit 2).
Status PrepareRunFolder(const RunSession& run, const std::vector<std::string>& param_args, RunParams* params,
                        std::vector<SampleRecord>* earlier) {
  if (run.resume) {
    TBP_ASSIGN_OR_RETURN(*earlier, PrepareResume(run.config, run.out, run.shard, params));
  }
  TBP_RETURN_IF_ERROR(WriteResolvedConfig(run.out, run.config));
  std::error_code ignored;
  if (!run.resume) {
    // The records of an earlier run into this folder are not this run's (a journal left by a
    // killed run would otherwise be read by a later --resume).
    std::filesystem::remove(std::filesystem::path(run.out) / ShardedName("manifest.jsonl", run.shard), ignored);
    std::filesystem::remove(ManifestJournalPath(run.out, run.shard), ignored);
  }
  if (run.shard.sharded()) {
    // This shard's files from an earlier run into the same folder must not be merged.
    for (const char* name : {"latency.json", "latency.txt", "profile.json", "metrics.json", "metrics.md"}) {
      std::filesystem::remove(std::filesystem::path(run.out) / ShardedName(name, run.shard), ignored);
    }
  }
  params->output_dir = run.out;
  for (const auto& kv : param_args) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos) return InvalidArgumentError("--param '" + kv + "': expected key=value");
    params->values[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  if (run.shard.sharded()) {
    if (Status s = ShardParams(run.config, run.shard, params); !s.ok()) {
      return InvalidArgumentError(run.graph_path + ": " + s.message());
    }
  }
  return OkStatus();
}

// Runs the graph with the progress line, the journal of finished samples and the stop
// requests: this rank's signal, or (under torchrun) another rank's.
RunResult RunWithProgress(const RunSession& run, const ValidatedGraph& graph, const RunParams& params,
                          ManifestJournal* journal, StopState* stop) {
  std::optional<Progress> progress;
  if (run.prints) progress.emplace(run.who + " " + run.config.name());
  InstallInterruptHandlers();
  bool journal_failed = false;
  RunHooks hooks;
  // Under torchrun a signal may reach one worker only (a scheduler's SIGTERM, a kill): it
  // stops its shard and tells the others through the store, which stop theirs too, instead
  // of running their shards to the end while it waits. Called on the source's thread.
  hooks.stop_requested = [&] {
    if (const int signal = InterruptSignal(); signal != 0) {
      if (run.group && !stop->announced) run.group->RequestStop(signal);
      stop->announced = true;
      return true;
    }
    if (run.group && !stop->by_peer) stop->by_peer = run.group->PeerStop();
    return stop->by_peer.has_value();
  };
  hooks.on_start = [&](int64_t expected) {
    if (progress) progress->Start(expected);
  };
  hooks.on_sample_done = [&](const SampleRecord& r) {
    if (progress) progress->Tick(!r.done);
    if (Status s = journal->Append(r); !s.ok() && !journal_failed) {
      journal_failed = true;  // the manifest is still written at the end
      std::cerr << run.who << ": " << s.message() << "\n";
    }
  };
  RunResult result = RunGraph(graph, params, hooks);
  if (progress) progress->Finish();
  return result;
}

// --resume: the earlier run's records joined to this run's, and what each part did.
void MergeResumed(const RunSession& run, const std::vector<SampleRecord>& earlier, const SampleTally& tally,
                  RunResult* result) {
  const size_t now = result->samples.size();
  result->samples = MergeResumedRecords(earlier, result->samples);
  if (run.prints) {
    std::cout << run.who << ": resumed " << run.out << ": " << tally.started << " samples run now, "
              << result->samples.size() - now << " finished earlier were skipped\n";
  }
}

// Prints the profile, the summary and the threads; returns the run's exit code so far (0, 1
// when the run failed, 3 when samples failed).
int ReportRun(const RunSession& run, const RunResult& result) {
  const std::string latency = ShardedName("latency", run.shard);
  const std::string& out = run.out;
  if (result.profile.node_size() > 0 && run.prints) {
    std::cout << Profiler::FormatTable(result.profile);
    std::cout << "profile: " << out << "/" << latency << ".json, " << out << "/" << latency << ".txt"
              << (result.trace_json.empty()
                      ? ""
                      : ", " + out + "/" + ShardedName("profile.json", run.shard) + " (Chrome trace)")
              << "\n";
  }
  // Every rank names its own failed samples; the summary is rank 0's (or the merge's).
  if (run.prints || result.failed_count() > 0)
    (run.prints ? std::cout : std::cerr) << (run.prints ? "" : run.who + ": ") << SummarizeRun(result) << "\n";
  if (run.prints) {
    std::cout << "threads: " << result.num_threads << " TBB, " << result.intra_op_threads
              << " LibTorch intra-op per body; outputs in " << out << "\n";
  }
  if (!result.status.ok()) {
    std::cerr << run.who << ": " << result.status.message() << "\n";
    return 1;
  }
  return result.failed_count() > 0 ? 3 : 0;
}

// How a stopped run ended: this rank's own signal, or another rank's (told through the store);
// 0 when it was not stopped.
int StopCode(const RunResult& result, const StopState& stop) {
  if (InterruptSignal() != 0) return result.interrupted ? 128 + InterruptSignal() : 0;
  return stop.by_peer ? 128 + (stop.by_peer->signal == SIGTERM ? SIGTERM : SIGINT) : 0;
}

void ReportStop(const RunSession& run, const StopState& stop, const SampleTally& tally) {
  const std::string why = InterruptSignal() != 0 ? StrCat() << "interrupted by " << InterruptSignalName()
                                                 : StrCat()
                                                       << "stopped because rank " << stop.by_peer->rank
                                                       << " was interrupted by " << SignalName(stop.by_peer->signal);
  std::cerr << run.who << ": " << why << ": the " << tally.started << " samples it had started finished; they and the "
            << tally.cancelled << " it had not started (cancelled) are in " << run.out << "/"
            << ShardedName("manifest.jsonl", run.shard) << "; --resume goes on\n";
}

// Under torchrun every rank meets here, stopped or not, so that none is left waiting for one
// that has gone, and rank 0 (which may host the store) leaves last. Rank 0 waits for every
// rank's files however long the slowest shard takes (no deadline while their heartbeats go
// on); a lost rank's samples stay accounted for. Returns the exit code, 1 when the meeting failed.
int MeetEveryRank(const RunSession& run, bool stopped, const SampleTally& tally, StopState* stop, int code) {
  if (Status everyone = run.group->WaitForEveryRank("end of the sharded run"); !everyone.ok()) {
    std::cerr << run.who << ": " << everyone.message() << "\n";
    code = 1;
  }
  // A rank whose shard ended before another's stop still reports the split as stopped.
  if (!stopped && InterruptSignal() == 0) {
    stop->by_peer = run.group->PeerStop(/*fresh=*/true);
    if (stop->by_peer) ReportStop(run, *stop, tally);
  }
  return code;
}

// A --shard job names how to merge; under torchrun rank 0 merges every rank's manifest.
int FinishShards(const RunSession& run, int code) {
  if (run.shard.sharded() && !run.launched) {
    std::cout << run.who << ": shard " << run.shard.index << " of " << run.shard.count
              << " done; merge the shards' folders with "
              << "`tbp metrics --merge DIR... --out DIR`\n";
    return code;
  }
  if (!run.launched) return code;
  if (!run.group->is_main()) return code;
  StatusOr<ManifestMerge> merged = MergeShardManifests({run.out}, run.out);
  if (!merged.ok()) {
    std::cerr << run.who << ": merging the shard manifests: " << merged.status().message() << "\n";
    return 1;
  }
  std::cout << run.who << ": " << merged->Summary() << "; " << run.out << "/manifest.jsonl\n";
  if (code == 0 && merged->failed > 0) code = 3;
  return code;
}

}  // namespace

int ExecuteRun(const std::string& who, const GraphConfig& config, const std::string& graph_path, const std::string& out,
               const std::vector<std::string>& param_args, const Ranks* ranks, bool resume) {
  const bool launched = ranks && ranks->launched();
  const ShardId shard = ranks ? ranks->shard : ShardId{};
  const bool prints = !ranks || ranks->prints();
  const RunSession run{
      who, config, graph_path, out, resume, shard, prints, launched, launched ? ranks->group : nullptr};
  auto graph = BuildGraph(config);
  if (!graph.ok()) return Fail(run, "invalid graph " + graph_path + ":\n" + graph.status().message(), 2);
  RunParams params;
  std::vector<SampleRecord> earlier;  // what the run being resumed recorded
  if (Status s = PrepareRunFolder(run, param_args, &params, &earlier); !s.ok()) return Fail(run, s.message(), 2);
  StatusOr<std::unique_ptr<ManifestJournal>> journal = ManifestJournal::Start(out, shard);
  if (!journal.ok()) return Fail(run, journal.status().message(), 1);

  StopState stop;
  RunResult result = RunWithProgress(run, *graph, params, journal->get(), &stop);
  const SampleTally tally{result.samples.size() - result.cancelled_count(),
                          static_cast<size_t>(result.cancelled_count())};
  if (resume) MergeResumed(run, earlier, tally, &result);
  if (Status s = WriteRunOutputs(out, result, shard); !s.ok()) return Fail(run, s.message(), 1);
  (*journal)->Remove();
  int code = ReportRun(run, result);
  // Said before the meeting: the launcher may end the ranks still running once one exits.
  const bool stopped = StopCode(result, stop) != 0;
  if (stopped) ReportStop(run, stop, tally);
  if (launched) code = MeetEveryRank(run, stopped, tally, &stop, code);
  if (const int stop_code = StopCode(result, stop); stop_code != 0) return stop_code;
  return FinishShards(run, code);
}

void AddRunCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("run", "Run a graph over its source, writing a run folder");
  static RunArgs args;
  GraphFlagTexts texts;
  texts.set = "Override one field: node.field=value, executor.x=v, profiler.x=v";
  AddGraphFlags(cmd, &args.sources, texts);
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_flag("--profile", args.profile, "Profile per-stage latency (table, latency.json, Chrome trace)");
  cmd->add_flag("--fail-fast", args.fail_fast, "Cancel the run at the first failed sample");
  cmd->add_flag("--resume", args.resume,
                "Go on with the run in --out: skip the scenes it finished, run the rest, one manifest for both");
  AddParamFlag(cmd, &args.params);
  AddRankOptions(cmd, &args.rank_args, /*with_shard=*/true);
  AddParamShorthands(cmd, &args.params);
  cmd->callback([exit_code] { *exit_code = RunMain(args); });
}

}  // namespace tbp::app
