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
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/tbp/ablation_table.h"
#include "apps/tbp/commands.h"
#include "apps/tbp/evaluation_graph.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/training_job.h"
#include "core/graph_config.h"
#include "core/run_outputs.h"
#include "core/shard_outputs.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

struct AblateArgs {
  GraphSources base;
  std::vector<std::string> overlays;
  std::string config;
  std::vector<std::string> train_sets;
  std::string dataroot, version = "v1.0-trainval", split, val_split, out;
  bool no_base = false;
  int seeds = 1;
  bool resume = false;
  RankArgs rank_args;
};

struct Variant {
  std::string name;     // folder and row name
  std::string overlay;  // empty for the base
  GraphConfig config;
};

// What the table is of: a resumed ablation must be the same one.
Json SetupRecord(const AblateArgs& args, const TrainOptions& options) {
  auto absolute = [](const std::string& p) { return p.empty() ? p : fs::absolute(p).lexically_normal().string(); };
  Json overlays = Json::array();
  for (const std::string& o : args.overlays) overlays.push_back(absolute(o));
  std::string train_options;
  google::protobuf::TextFormat::PrintToString(options, &train_options);
  return {{"base", absolute(args.base.graph_path)},
          {"overlays", overlays},
          {"sets", args.base.sets},
          {"no_base", args.no_base},
          {"seeds", args.seeds},
          {"train_options", train_options},
          {"dataroot", absolute(args.dataroot)},
          {"version", args.version},
          {"split", args.split},
          {"val_split", args.val_split}};
}

// Writes the setup of a new ablation, or checks a resumed one against it. Empty = go on.
std::string PrepareOutFolder(const AblateArgs& args, const Json& setup) {
  const fs::path path = fs::path(args.out) / "ablation_setup.json";
  std::error_code ec;
  if (!args.resume) {
    if (fs::exists(path, ec)) {
      return path.string() + " exists: " + args.out +
             " holds an ablation; pass --resume to continue it, or choose another --out";
    }
    fs::create_directories(args.out, ec);
    Status s = WriteFileAtomically(path.string(), setup.dump(2) + "\n");
    return s.ok() ? "" : std::string(s.message());
  }
  std::ifstream in(path);
  if (!in) return "--resume: " + path.string() + " does not exist (no ablation to continue there)";
  const Json saved = Json::parse(in, nullptr, false);
  if (saved.is_discarded() || !saved.is_object()) return "--resume: " + path.string() + " is not valid JSON";
  for (const auto& [key, value] : setup.items()) {
    if (!saved.contains(key) || saved[key] != value) {
      return "--resume: '" + key + "' differs from the ablation in " + path.string() + " (it was " +
             (saved.contains(key) ? saved[key].dump() : "absent") + ", now " + value.dump() +
             "); resume with the same command line, or choose another --out";
    }
  }
  return "";
}

fs::path RunDir(const AblateArgs& args, const std::string& variant, long long seed) {
  return fs::path(args.out) / variant / ("seed_" + std::to_string(seed));
}

// The variant's graph for seed offset k: every model part's first weights drawn with its
// own init seed + k.
StatusOr<GraphConfig> WithInitSeedOffset(GraphConfig config, int k) {
  if (k == 0) return config;
  std::vector<std::string> sets;
  for (const NodeConfig& node : config.node()) {
    TBP_ASSIGN_OR_RETURN(auto options, UnpackNodeOptions(node));
    if (!options) continue;
    const auto* init = options->GetDescriptor()->FindFieldByName("init");
    if (init == nullptr || init->type() != google::protobuf::FieldDescriptor::TYPE_MESSAGE) continue;
    const auto& init_options = options->GetReflection()->GetMessage(*options, init);
    const auto* seed = init_options.GetDescriptor()->FindFieldByName("seed");
    if (seed == nullptr) continue;
    const int64_t value = init_options.GetReflection()->GetInt64(init_options, seed);
    sets.push_back(node.name() + ".init.seed=" + std::to_string(value + k));
  }
  for (const std::string& s : sets) TBP_RETURN_IF_ERROR(ApplySet(&config, s));
  return config;
}

Json Identity(const Variant& v) {
  Json row = {{"variant", v.name}, {"overlay", v.overlay}};
  for (const NodeConfig& node : v.config.node()) {
    if (node.node() == "PoseSyncNode") row["bev"] = "PoseSync";
    if (node.node() == "LiftSplatNode") row["bev"] = "Warp";
    if (node.node() == "TemporalModelNode") {
      auto options = UnpackNodeOptions(node);
      if (options.ok() && *options) {
        const auto* field = (*options)->GetDescriptor()->FindFieldByName("impl");
        if (field != nullptr) row["temporal"] = (*options)->GetReflection()->GetString(**options, field);
      }
    }
  }
  return row;
}

// --resume: every run folder an earlier invocation started holds its graph as resolved then
// (graph.pbtxt); a config file edited since would mix two models in one table. Empty = same.
std::string CheckRunGraphs(const AblateArgs& args, const std::vector<Variant>& variants, const TrainOptions& options) {
  for (const Variant& v : variants) {
    for (int k = 0; k < args.seeds; ++k) {
      const fs::path file = RunDir(args, v.name, options.seed() + k) / "graph.pbtxt";
      std::ifstream in(file);
      if (!in) continue;  // not started yet
      std::stringstream saved;
      saved << in.rdbuf();
      StatusOr<std::string> now = ResolvedConfigText(*WithInitSeedOffset(v.config, k));
      if (!now.ok()) return std::string(now.status().message());
      if (saved.str() != *now) {
        return "--resume: " + file.string() + " differs from variant '" + v.name +
               "' as its configs resolve now (a config file changed since that run started); resume with the "
               "configs it ran with, or choose another --out";
      }
    }
  }
  return "";
}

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
  stages::EvaluationSettings settings;  // for the grid's cell size
  if (!stages::AddEvaluationNodes(&evaluated, &settings).ok()) return;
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

int AblateMain(AblateArgs args) {
  const auto dirs = DefaultPluginDirs();
  args.base.plugin_dirs.insert(args.base.plugin_dirs.end(), dirs.begin(), dirs.end());
  if (args.seeds < 1) {
    std::cerr << "tbp ablate: --seeds must be at least 1 (got " << args.seeds << ")\n";
    return 2;
  }
  auto options = LoadTrainOptions(args.config, args.train_sets);
  if (!options.ok()) {
    std::cerr << "tbp ablate: " << options.status().message() << "\n";
    return 2;
  }
  if (args.val_split.empty()) args.val_split = options->val_split();
  if (args.val_split.empty()) {
    std::cerr << "tbp ablate: no validation split: pass --val-split or set val_split in the training options\n";
    return 2;
  }
  options->set_val_split(args.val_split);
  std::vector<Variant> variants;
  if (!args.no_base) variants.push_back({fs::path(args.base.graph_path).stem().string(), "", {}});
  for (const std::string& o : args.overlays) variants.push_back({fs::path(o).stem().string(), o, {}});
  for (size_t i = 0; i < variants.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (variants[i].name == variants[j].name) {
        std::cerr << "tbp ablate: two variants are named '" << variants[i].name << "' (" << variants[j].overlay << ", "
                  << variants[i].overlay << "); rename one file\n";
        return 2;
      }
    }
  }
  // Resolve every variant and seed before training any, so a bad overlay fails in seconds.
  for (Variant& v : variants) {
    GraphSources sources = args.base;
    if (!v.overlay.empty()) sources.overlay_paths.push_back(v.overlay);
    auto config = ResolveGraph(sources);
    Status seeded = config.ok() ? WithInitSeedOffset(*config, args.seeds - 1).status() : config.status();
    if (!seeded.ok()) {
      std::cerr << "tbp ablate: variant '" << v.name << "': " << seeded.message() << "\n";
      return 2;
    }
    v.config = *config;
  }
  StatusOr<Ranks> ranks = ConnectRanks(args.rank_args);
  if (!ranks.ok()) {
    std::cerr << "tbp ablate: " << ranks.status().message() << "\n";
    return 2;
  }
  const std::string who = Who("tbp ablate", *ranks);
  const bool prints = ranks->prints();
  std::string problem;
  if (prints) {
    problem = PrepareOutFolder(args, SetupRecord(args, *options));
    if (problem.empty() && args.resume) problem = CheckRunGraphs(args, variants, *options);
  }
  StatusOr<Json> prepared = FromRankZero(*ranks, problem, "ablation folder check");
  if (!prepared.ok() || !prepared->get<std::string>().empty()) {
    std::cerr << who << ": " << (prepared.ok() ? prepared->get<std::string>() : prepared.status().message()) << "\n";
    return 2;
  }
  InstallInterruptHandlers();
  Json rows = Json::array();
  int worst = 0;
  const size_t total = variants.size() * static_cast<size_t>(args.seeds);
  size_t position = 0;
  for (const Variant& v : variants) {
    Json runs = Json::array();
    // An ablation that stops at this variant's `last` run: rank 0 writes the table of the
    // finished variants plus this one's runs so far.
    auto write_tables_with = [&](const Json& last) {
      if (!prints) return;
      Json partial_runs = runs, partial_rows = rows;
      partial_runs.push_back(last);
      partial_rows.push_back(VariantRow(Identity(v), partial_runs));
      WriteTables(args, partial_rows);
    };
    for (int k = 0; k < args.seeds; ++k) {
      TrainOptions seeded = *options;
      seeded.set_seed(options->seed() + k);
      const fs::path dir = RunDir(args, v.name, seeded.seed());
      const std::string graph_path = v.overlay.empty() ? args.base.graph_path : v.overlay;
      Json plan;  // rank 0's: the record of a run kept from earlier, or whether to resume its training
      if (prints) {
        std::error_code ec;
        Json kept = args.resume ? FinishedEarlier(dir) : Json();
        if (!kept.is_null() && !kept.contains("vpq_flow_warp")) {
          // Kept from an ablation made before the flow-warped columns: score them now.
          ScoreFlowWarped(who, v.config, dir);
          const Json fresh = RunRecord(dir.string(), seeded.seed(), 0);
          for (const char* key : {"iou_flow_warp", "vpq_flow_warp"}) {
            if (fresh.contains(key)) kept[key] = fresh[key];
          }
          if (Status s = WriteFileAtomically((dir / "ablate_run.json").string(), kept.dump(2) + "\n"); !s.ok()) {
            std::cerr << who << ": " << s.message() << "\n";
          }
        }
        plan = {{"kept", kept}, {"resume_training", args.resume && fs::exists(dir / "train_state.pt", ec)}};
      }
      // The backfill above is rank 0's alone and may take a while at paper scale: the others
      // wait for it without a deadline (as long as rank 0's heartbeat goes on).
      if (args.resume && ranks->launched()) {
        if (Status s = ranks->group->WaitForEveryRank("ablation run plan"); !s.ok()) {
          std::cerr << who << ": " << s.message() << "\n";
          return 1;
        }
      }
      StatusOr<Json> agreed = FromRankZero(*ranks, plan, "ablation run plan");
      if (!agreed.ok()) {
        std::cerr << who << ": " << agreed.status().message() << "\n";
        return 1;
      }
      ++position;  // on every rank: it names the run's agreement below
      if (prints) {
        std::cout << who << ": run " << position << "/" << total << ": '" << v.name << "' seed " << seeded.seed()
                  << ((*agreed)["kept"].is_null() ? "" : ": finished earlier, kept") << std::endl;
      }
      Json record = (*agreed)["kept"];
      if (record.is_null()) {
        const int own = TrainAndEvaluate(args, v.name, *WithInitSeedOffset(v.config, k), graph_path, seeded, dir,
                                         (*agreed)["resume_training"].get<bool>(), *ranks);
        StatusOr<RunEnd> end = AgreeOnRunEnd(*ranks, own, "tbp ablate run " + std::to_string(position));
        if (!end.ok()) {
          std::cerr << who << ": " << end.status().message() << "\n";
          // What this rank knows, so the table still lists the run.
          if (prints) write_tables_with(RunRecord(dir.string(), seeded.seed(), own != 0 ? own : 1));
          return 1;
        }
        if (end->code == 0 || end->code == 3) {
          if (prints) ScoreFlowWarped(who, v.config, dir);
          // Rank 0's re-scoring takes seconds here, longer at paper scale: no deadline.
          if (ranks->launched()) {
            if (Status s = ranks->group->WaitForEveryRank("flow-warp re-scoring"); !s.ok()) {
              std::cerr << who << ": " << s.message() << "\n";
              return 1;
            }
          }
        }
        record = Json{{"exit_code", end->code}};
        if (prints) {
          record = RunRecord(dir.string(), seeded.seed(), end->code);
          if (Status s = WriteFileAtomically((dir / "ablate_run.json").string(), record.dump(2) + "\n"); !s.ok()) {
            std::cerr << who << ": " << s.message() << "\n";
            record["exit_code"] = 1;  // unrecorded: --resume would not know it finished
          }
        }
        // Interrupted, or failed under torchrun (a failed rank may have closed the process
        // group, so no further run could train): every rank stops here, as they agreed.
        const bool failed = end->code == 1 || end->code == 2;
        if (end->signal != 0 || (failed && ranks->launched())) {
          write_tables_with(record);
          if (prints) {
            std::cerr << who << ": '" << v.name << "' seed " << seeded.seed()
                      << (end->signal != 0 ? std::string(" was interrupted by ") + SignalName(end->signal)
                                           : " exited " + std::to_string(end->code) +
                                                 "; under torchrun the ablation "
                                                 "stops at a failed run")
                      << "; the same command with --resume continues it\n";
          }
          return end->signal != 0 ? 128 + end->signal : 1;
        }
      }
      if (record.value("exit_code", 1) != 0) worst = 1;
      runs.push_back(record);
    }
    rows.push_back(VariantRow(Identity(v), runs));
    if (prints) WriteTables(args, rows);  // after every variant: a long ablation shows its table as it goes
  }
  if (prints) {
    std::cout << AblationMarkdown(rows, args.val_split) << "tables: " << (fs::path(args.out) / "ablation.md").string()
              << ", " << (fs::path(args.out) / "ablation.json").string() << "\n";
  }
  return worst;
}

}  // namespace

void AddAblateCommand(CLI::App& app, int* exit_code) {
  auto* cmd =
      app.add_subcommand("ablate", "Train and evaluate graph variants with one budget; write the ablation table");
  static AblateArgs args;
  cmd->add_option("--base", args.base.graph_path, "Base graph (.pbtxt); its own row unless --no-base")->required();
  cmd->add_option("--overlay", args.overlays,
                  "One variant per overlay, merged into the base (e.g. configs/ablations/*.pbtxt)");
  cmd->add_option("--set", args.base.sets, "Override one graph field in every variant: node.field=value");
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
