// `tbp ablate --base G --overlay O1 [--overlay O2]... [--config TRAIN.pbtxt] [--train-set f=v]...
//  --dataroot D --version V --split TRAIN --val-split VAL --out DIR [--no-base] [--seeds N]
//  [--resume]`, also under torchrun (`torchrun --no_python --nproc_per_node=K tbp ablate ...`):
// trains every variant (the base graph, then the base with each overlay) with the same
// training options and step budget, once per seed, evaluates each checkpoint on VAL with
// tbp eval's graph, and writes DIR/ablation.md and DIR/ablation.json: one row per variant in
// the layout of the paper's Tables 1 and 3 (IoU and VPQ at short and long range; with several
// seeds the mean and every seed's value), plus the training cost.
// Seed k of N (k = 0..N-1) trains with the options' seed + k AND draws every model part's first
// weights with its graph seed + k, so the spread covers initialisation as well as data order.
// Each run keeps its own folder DIR/<variant>/seed_<s>/ (tbp train's files, eval/ inside, and
// ablate_run.json once it is trained and evaluated). DIR/ablation_setup.json records what the
// ablation is; --resume continues it (refused if anything in it changed): finished runs are
// kept, an interrupted one resumes from its train_state.pt, failed ones run again; a run folder
// whose graph.pbtxt differs from its variant's graph now (an edited config) is refused. Without
// --resume an existing ablation folder is refused rather than overwritten.
// Under torchrun every run trains data-parallel on all ranks (--config's batch_size is per
// rank, as in tbp train) and its eval is sharded; rank 0 alone decides which runs are kept,
// writes the folder's records and tables and prints; how each run ended the ranks agree on.
// A failed run may have closed the process group, so there the ablation stops after it
// (--resume reruns it).
// Exit codes: 0 all runs done; 1 a run failed (the table lists the others); 2 bad command
// line, config or resume; 130/143 interrupted (the table shows what finished).
#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "apps/tbp/ablation_setup.h"
#include "apps/tbp/ablation_table.h"
#include "apps/tbp/commands.h"
#include "apps/tbp/evaluation_graph.h"
#include "apps/tbp/graph_flags.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/training_job.h"
#include "core/graph_config.h"
#include "core/run_outputs.h"
#include "core/shard_outputs.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// The record of a run an earlier invocation trained and evaluated (--resume keeps it); null
// when there is none or that run failed.
Json FinishedEarlier(const fs::path& dir) {
  std::ifstream in(dir / "ablate_run.json");
  if (!in) return Json();
  const Json j = Json::parse(in, nullptr, false);
  return !j.is_discarded() && j.is_object() && j.value("exit_code", 1) == 0 ? j : Json();
}

// The run's saved raw heads re-scored with flow-warped future instances into
// <run>/eval/flow_warp/metrics.json (the table's "VPQ fw" columns): a second VPQ that reads what each
// temporal model's flow is worth. It re-scores files, so it takes seconds; a failure leaves
// those cells empty and says so, the run itself stands.
void ScoreFlowWarped(const std::string& who, const GraphConfig& graph, const fs::path& dir) {
  GraphConfig evaluated = graph;
  EvaluationSettings settings;  // for the grid's cell size
  if (!AddEvaluationNodes(&evaluated, &settings).ok()) return;
  const fs::path eval = dir / "eval";
  std::error_code ignored;
  fs::remove_all(eval / "flow_warp", ignored);  // a failure below must not leave an older score
  MetricsRequest request;
  request.pred = eval.string();
  request.gt = (eval / "labels").string();
  request.out = (eval / "flow_warp" / "metrics.json").string();
  request.resolution = settings.resolution;
  request.flow_warp = true;
  request.quiet = true;
  if (ExecuteMetrics(request) != 0) {
    std::cerr << who << ": warning: re-scoring " << eval.string()
              << " with flow-warped instances failed; its VPQ fw cells stay empty\n";
  }
}

// Trains and evaluates one (variant, seed) run in `dir`; returns its exit code.
// `resume_training`: rank 0's finding that an interrupted run left its train_state.pt.
int TrainAndEvaluate(const AblateArgs& args, const std::string& variant, const GraphConfig& graph,
                     const std::string& graph_path, const TrainOptions& options, const fs::path& dir,
                     bool resume_training, const Ranks& ranks) {
  const std::string who = Who("tbp ablate " + variant, ranks);  // names the variant in progress lines and errors
  TrainingJob job;
  job.graph = graph;
  job.graph_path = graph_path;
  job.options = options;
  job.dataroot = args.dataroot;
  job.version = args.version;
  job.split = args.split;
  job.out = dir.string();
  job.evaluate = false;  // one evaluation per run, below
  job.resume = resume_training;
  int code = RunTrainingJob(who, job, &ranks);
  if (code != 0) return code;
  EvalOptions eval;
  eval.print_table = false;
  return ExecuteEval(who, graph, graph_path, (dir / "eval").string(),
                     {"dataroot=" + args.dataroot, "version=" + args.version, "split=" + args.val_split,
                      "checkpoint=" + (dir / "checkpoint.pt").string()},
                     eval, &ranks);
}

// How one run ended, the same on every rank: `code` is the worst exit code of the ranks (a
// failure, 1 or 2, before some failed samples, 3, before a run cut short, 128 + signal; a run
// every rank finished is 0 even if a signal came after) and `signal` the interrupt any rank
// saw (0 when none), after which the ablation stops. Under torchrun it is agreed through the
// store, which outlives a process group a failed rank has closed, so every rank takes the same
// branch afterwards; a rank whose own signal came late still stops with the others.
struct RunEnd {
  int code = 0;
  int signal = 0;
};

StatusOr<RunEnd> AgreeOnRunEnd(const Ranks& ranks, int own_code, const std::string& key) {
  std::vector<std::pair<int, int>> ends;  // (code, signal) per rank
  if (!ranks.launched()) {
    ends.push_back({own_code, InterruptSignal()});
  } else {
    // Named, not counted: a rank that failed before some of the trainer's rounds still meets.
    TBP_ASSIGN_OR_RETURN(std::vector<std::string> all,
                         ranks.group->AllGatherNamed(key, Json::array({own_code, InterruptSignal()}).dump()));
    for (const std::string& text : all) {
      const Json j = Json::parse(text, nullptr, false);
      TBP_RET_CHECK(j.is_array() && j.size() == 2, "'" << key << "': a rank sent '" << text << "'");
      ends.push_back({j[0].get<int>(), j[1].get<int>()});
    }
  }
  RunEnd end;
  for (const auto& [code, signal] : ends) {
    if (signal != 0) end.signal = signal;
    if (code >= 128 && end.signal == 0) end.signal = code > 128 ? code - 128 : SIGINT;
  }
  auto any = [&](int code) {
    return std::any_of(ends.begin(), ends.end(), [&](const auto& e) { return e.first == code; });
  };
  if (any(1)) {
    end.code = 1;
  } else if (any(2)) {
    end.code = 2;
  } else if (any(3)) {
    end.code = 3;
  } else if (std::any_of(ends.begin(), ends.end(), [](const auto& e) { return e.first >= 128; })) {
    end.code = 128 + end.signal;  // cut short; a run that finished before the signal keeps 0
  }
  return end;
}

// Rank 0's `value` on every rank: what rank 0 alone decides (which runs are kept, how each
// ended) the others follow, so every rank walks the same runs.
StatusOr<Json> FromRankZero(const Ranks& ranks, const Json& value, const std::string& what) {
  if (!ranks.launched()) return value;
  std::string bytes = ranks.prints() ? value.dump() : std::string();
  TBP_RETURN_IF_ERROR(ranks.group->BroadcastBytes(&bytes, 0, what));
  return Json::parse(bytes);
}

void WriteTables(const AblateArgs& args, const Json& rows) {
  const fs::path out(args.out);
  for (auto [name, text] : {std::pair{"ablation.json", rows.dump(2) + "\n"},
                            std::pair{"ablation.md", AblationMarkdown(rows, args.val_split)}}) {
    Status s = WriteFileAtomically((out / name).string(), text);
    if (!s.ok()) std::cerr << "tbp ablate: " << s.message() << "\n";
  }
}

// What every run of the ablation shares, and how far it has got.
struct Ablation {
  const AblateArgs& args;
  const TrainOptions& options;
  const Ranks& ranks;
  const std::string who;
  const bool prints;          // rank 0: decides which runs are kept, records, writes the tables, prints
  const size_t total;         // runs in all
  size_t position = 0;        // the run under way, 1-based; counted on every rank, it names their agreements
  Json rows = Json::array();  // the finished variants' rows
  int worst = 0;              // the exit code so far: 1 once a run did not finish
};

// One variant's runs, as they finish.
struct VariantRuns {
  const Variant& variant;
  Json runs = Json::array();
};

// One (variant, seed) run: its seed offset, training options (seed + k) and folder.
struct SeedRun {
  int k = 0;
  TrainOptions options;
  fs::path dir;
};

// An ablation that stops at this variant's `last` run: rank 0 writes the table of the
// finished variants plus this one's runs so far.
void WriteTablesWith(const Ablation& a, const VariantRuns& v, const Json& last) {
  if (!a.prints) return;
  Json partial_runs = v.runs, partial_rows = a.rows;
  partial_runs.push_back(last);
  partial_rows.push_back(VariantRow(VariantIdentity(v.variant), partial_runs));
  WriteTables(a.args, partial_rows);
}

// Rank 0's plan for a run: the record of a run kept from earlier, or whether to resume its
// training.
Json PlanRun(const Ablation& a, const Variant& v, const SeedRun& run) {
  std::error_code ec;
  Json kept = a.args.resume ? FinishedEarlier(run.dir) : Json();
  if (!kept.is_null() && !kept.contains("vpq_flow_warp")) {
    // Kept from an ablation made before the flow-warped columns: score them now.
    ScoreFlowWarped(a.who, v.config, run.dir);
    const Json fresh = RunRecord(run.dir.string(), run.options.seed(), 0);
    for (const char* key : {"iou_flow_warp", "vpq_flow_warp"}) {
      if (fresh.contains(key)) kept[key] = fresh[key];
    }
    if (Status s = WriteFileAtomically((run.dir / "ablate_run.json").string(), kept.dump(2) + "\n"); !s.ok()) {
      std::cerr << a.who << ": " << s.message() << "\n";
    }
  }
  return Json{{"kept", kept}, {"resume_training", a.args.resume && fs::exists(run.dir / "train_state.pt", ec)}};
}

// Rank 0's plan on every rank. Rank 0's backfill in PlanRun may take a while at paper scale:
// the others wait for it without a deadline (as long as rank 0's heartbeat goes on).
StatusOr<Json> AgreeOnPlan(const Ablation& a, const Variant& v, const SeedRun& run) {
  Json plan;
  if (a.prints) plan = PlanRun(a, v, run);
  if (a.args.resume && a.ranks.launched()) {
    TBP_RETURN_IF_ERROR(a.ranks.group->WaitForEveryRank("ablation run plan"));
  }
  return FromRankZero(a.ranks, plan, "ablation run plan");
}

// Rank 0 re-scores a finished run flow-warped; the others wait (seconds here, longer at paper
// scale: no deadline).
Status RescoreFlowWarped(const Ablation& a, const Variant& v, const SeedRun& run) {
  if (a.prints) ScoreFlowWarped(a.who, v.config, run.dir);
  if (a.ranks.launched()) return a.ranks.group->WaitForEveryRank("flow-warp re-scoring");
  return OkStatus();
}

// The run's record as every rank agreed it ended; rank 0's is read from its folder and kept
// in <run>/ablate_run.json.
Json RecordRun(const Ablation& a, const SeedRun& run, int code) {
  Json record = Json{{"exit_code", code}};
  if (a.prints) {
    record = RunRecord(run.dir.string(), run.options.seed(), code);
    if (Status s = WriteFileAtomically((run.dir / "ablate_run.json").string(), record.dump(2) + "\n"); !s.ok()) {
      std::cerr << a.who << ": " << s.message() << "\n";
      record["exit_code"] = 1;  // unrecorded: --resume would not know it finished
    }
  }
  return record;
}

// Interrupted, or failed under torchrun (a failed rank may have closed the process group, so
// no further run could train): every rank stops here, as they agreed. Returns the exit code
// the ablation stops with, or nullopt to go on.
std::optional<int> StopAfter(const Ablation& a, const VariantRuns& v, const SeedRun& run, const RunEnd& end,
                             const Json& record) {
  const bool failed = end.code == 1 || end.code == 2;
  if (end.signal == 0 && !(failed && a.ranks.launched())) return std::nullopt;
  WriteTablesWith(a, v, record);
  if (a.prints) {
    std::cerr << a.who << ": '" << v.variant.name << "' seed " << run.options.seed()
              << (end.signal != 0 ? std::string(" was interrupted by ") + SignalName(end.signal)
                                  : " exited " + std::to_string(end.code) +
                                        "; under torchrun the ablation "
                                        "stops at a failed run")
              << "; the same command with --resume continues it\n";
  }
  return end.signal != 0 ? 128 + end.signal : 1;
}

// A run no earlier invocation finished: trains and evaluates it, agrees with the other ranks
// on how it ended and records it into *record. Returns the exit code the ablation stops with,
// or nullopt to go on.
std::optional<int> TrainAndRecord(const Ablation& a, const VariantRuns& v, const SeedRun& run, bool resume_training,
                                  Json* record) {
  const Variant& variant = v.variant;
  const std::string graph_path = variant.overlay.empty() ? a.args.base.graph_path : variant.overlay;
  const int own = TrainAndEvaluate(a.args, variant.name, *WithInitSeedOffset(variant.config, run.k), graph_path,
                                   run.options, run.dir, resume_training, a.ranks);
  StatusOr<RunEnd> end = AgreeOnRunEnd(a.ranks, own, "tbp ablate run " + std::to_string(a.position));
  if (!end.ok()) {
    std::cerr << a.who << ": " << end.status().message() << "\n";
    // What this rank knows, so the table still lists the run.
    if (a.prints) WriteTablesWith(a, v, RunRecord(run.dir.string(), run.options.seed(), own != 0 ? own : 1));
    return 1;
  }
  if (end->code == 0 || end->code == 3) {
    if (Status s = RescoreFlowWarped(a, variant, run); !s.ok()) {
      std::cerr << a.who << ": " << s.message() << "\n";
      return 1;
    }
  }
  *record = RecordRun(a, run, end->code);
  return StopAfter(a, v, run, *end, *record);
}

// The ablation's run of seed offset k of the variant: kept from earlier or trained now, its
// record added to the variant's runs. Returns the exit code the ablation stops with, or nullopt
// to go on.
std::optional<int> RunSeed(Ablation& a, VariantRuns& v, int k) {
  SeedRun run{k, a.options, {}};
  run.options.set_seed(a.options.seed() + k);
  run.dir = RunDir(a.args, v.variant.name, run.options.seed());
  StatusOr<Json> agreed = AgreeOnPlan(a, v.variant, run);
  if (!agreed.ok()) {
    std::cerr << a.who << ": " << agreed.status().message() << "\n";
    return 1;
  }
  ++a.position;  // on every rank: it names the run's agreement in TrainAndRecord
  if (a.prints) {
    std::cout << a.who << ": run " << a.position << "/" << a.total << ": '" << v.variant.name << "' seed "
              << run.options.seed() << ((*agreed)["kept"].is_null() ? "" : ": finished earlier, kept") << std::endl;
  }
  Json record = (*agreed)["kept"];
  if (record.is_null()) {
    if (std::optional<int> stop = TrainAndRecord(a, v, run, (*agreed)["resume_training"].get<bool>(), &record)) {
      return stop;
    }
  }
  if (record.value("exit_code", 1) != 0) a.worst = 1;
  v.runs.push_back(record);
  return std::nullopt;
}

int AblateMain(AblateArgs args) {
  args.base = WithDefaultPluginDirs(args.base);
  StatusOr<TrainOptions> options = LoadAblationOptions(&args);
  if (!options.ok()) {
    std::cerr << "tbp ablate: " << options.status().message() << "\n";
    return 2;
  }
  StatusOr<std::vector<Variant>> variants = ResolveVariants(args);
  if (!variants.ok()) {
    std::cerr << "tbp ablate: " << variants.status().message() << "\n";
    return 2;
  }
  StatusOr<Ranks> ranks = ConnectRanks(args.rank_args);
  if (!ranks.ok()) {
    std::cerr << "tbp ablate: " << ranks.status().message() << "\n";
    return 2;
  }
  Ablation a{args,
             *options,
             *ranks,
             Who("tbp ablate", *ranks),
             ranks->prints(),
             variants->size() * static_cast<size_t>(args.seeds)};
  std::string problem;
  if (a.prints) problem = PrepareAblationFolder(args, *variants, *options);
  StatusOr<Json> prepared = FromRankZero(*ranks, problem, "ablation folder check");
  if (!prepared.ok() || !prepared->get<std::string>().empty()) {
    std::cerr << a.who << ": " << (prepared.ok() ? prepared->get<std::string>() : prepared.status().message()) << "\n";
    return 2;
  }
  InstallInterruptHandlers();
  for (const Variant& v : *variants) {
    VariantRuns runs{v};
    for (int k = 0; k < args.seeds; ++k) {
      if (std::optional<int> stop = RunSeed(a, runs, k)) return *stop;
    }
    a.rows.push_back(VariantRow(VariantIdentity(v), runs.runs));
    if (a.prints) WriteTables(args, a.rows);  // after every variant: a long ablation shows its table as it goes
  }
  if (a.prints) {
    std::cout << AblationMarkdown(a.rows, args.val_split) << "tables: " << (fs::path(args.out) / "ablation.md").string()
              << ", " << (fs::path(args.out) / "ablation.json").string() << "\n";
  }
  return a.worst;
}

}  // namespace

void AddAblateCommand(CLI::App& app, int* exit_code) {
  auto* cmd =
      app.add_subcommand("ablate", "Train and evaluate graph variants with one budget; write the ablation table");
  static AblateArgs args;
  GraphFlagTexts texts;
  texts.graph_flag = "--base";
  texts.graph = "Base graph (.pbtxt); its own row unless --no-base";
  texts.overlay = "One variant per overlay, merged into the base (e.g. configs/ablations/*.pbtxt)";
  texts.set = "Override one graph field in every variant: node.field=value";
  AddGraphFlags(cmd, &args.base, texts, /*overlay_paths=*/&args.overlays);
  cmd->add_option("--config", args.config, "Training options (tbp.TrainOptions text), the same for every variant");
  cmd->add_option("--train-set", args.train_sets, "Override one training option: field.sub=value");
  cmd->add_option("--dataroot", args.dataroot, "nuScenes root")->required();
  cmd->add_option("--version", args.version, "nuScenes version folder")->capture_default_str();
  cmd->add_option("--split", args.split, "Training split")->required();
  cmd->add_option("--val-split", args.val_split, "Evaluation split (default: the training options' val_split)");
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_flag("--no-base", args.no_base, "Only the overlay variants");
  cmd->add_option("--seeds", args.seeds,
                  "Runs per variant: seed k trains with seed + k and draws its first weights with each part's "
                  "init seed + k; the table shows the mean and every seed")
      ->capture_default_str();
  cmd->add_flag("--resume", args.resume,
                "Continue the ablation in --out: keep finished runs, resume an interrupted one, rerun failed ones");
  AddRankOptions(cmd, &args.rank_args, /*with_shard=*/false);
  cmd->callback([exit_code] { *exit_code = AblateMain(args); });
}

}  // namespace tbp::app
