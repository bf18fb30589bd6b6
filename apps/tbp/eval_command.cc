// `tbp eval --graph G [--overlay O]... [--set k=v]... --dataroot D --version V --split S
//  [--checkpoint C] --out DIR [--warp fiery|rigid] [--future-instances per-frame|flow-warp] [--profile]`: `tbp run` of
//  G with the
// evaluation half added to the same graph (apps/tbp/evaluation_graph.h):
// post-processing, labels and the metrics sink. Writes the run folder, DIR/instances/<token>/
// {instance,segmentation}.npy (tbp labels' layout) and DIR/metrics.json + metrics.md, and
// prints the table; the scored samples' labels go to DIR/labels/<token>/. With --visualize it
// also draws DIR/pictures (tbp visualize of the instances against those labels). Exit codes
// as `tbp run`. Sharded like `tbp run`: under torchrun rank 0 sums the shards' metric counts
// into DIR/metrics.json; with --shard I/N each job writes metrics.shard-I-of-N.json for
// `tbp metrics --merge`. With --resume it goes on with the eval in DIR (as `tbp run --resume`);
// the metrics sink starts from the per-sample counts the earlier part recorded, so
// metrics.json equals an uninterrupted eval's.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "apps/tbp/commands.h"
#include "apps/tbp/evaluation_graph.h"
#include "apps/tbp/graph_flags.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/shard_merge.h"
#include "core/graph_config.h"

namespace tbp::app {
namespace {

struct EvalArgs {
  GraphSources sources;
  std::string out;
  std::string warp = "fiery";
  std::string future_instances = "per-frame";
  bool profile = false;
  bool visualize = false;
  bool resume = false;
  std::vector<std::string> params;
  RankArgs rank_args;
};

std::string ParamOf(const std::vector<std::string>& params, const std::string& key, const std::string& fallback) {
  std::string value = fallback;
  for (const std::string& kv : params) {
    if (kv.rfind(key + "=", 0) == 0) value = kv.substr(key.size() + 1);
  }
  return value;
}

int EvalMain(EvalArgs args) {
  args.sources = WithDefaultPluginDirs(args.sources);
  if (args.profile) args.sources.sets.push_back("profiler.enabled=true");
  if (args.warp != "fiery" && args.warp != "rigid") {
    std::cerr << "tbp eval: --warp must be fiery or rigid, got '" << args.warp << "'\n";
    return 2;
  }
  auto config = ResolveGraph(args.sources);
  if (!config.ok()) {
    std::cerr << "tbp eval: " << config.status().message() << "\n";
    return 2;
  }
  StatusOr<bool> flow_warp = ParseFlowWarp(args.future_instances);
  if (!flow_warp.ok()) {
    std::cerr << "tbp eval: " << flow_warp.status().message() << "\n";
    return 2;
  }
  EvalOptions options;
  options.rigid_warp = args.warp == "rigid";
  options.flow_warp_instances = *flow_warp;
  options.visualize = args.visualize;
  options.resume = args.resume;
  StatusOr<Ranks> ranks = ConnectRanks(args.rank_args);
  if (!ranks.ok()) {
    std::cerr << "tbp eval: " << ranks.status().message() << "\n";
    return 2;
  }
  return ExecuteEval(Who("tbp eval", *ranks), *config, args.sources.graph_path, args.out, args.params, options,
                     &*ranks);
}

}  // namespace

StatusOr<bool> ParseFlowWarp(const std::string& future_instances) {
  TBP_RET_CHECK(future_instances == "per-frame" || future_instances == "flow-warp",
                "--future-instances must be per-frame or flow-warp, got '" << future_instances << "'");
  return future_instances == "flow-warp";
}

int ExecuteEval(const std::string& who, GraphConfig config, const std::string& graph_path, const std::string& out,
                const std::vector<std::string>& params, const EvalOptions& options, const Ranks* ranks) {
  const ShardId shard = ranks ? ranks->shard : ShardId{};
  const bool launched = ranks && ranks->launched();
  EvaluationSettings settings;
  settings.warp = options.rigid_warp ? LabelsNodeOptions::RIGID : LabelsNodeOptions::FIERY;
  if (options.flow_warp_instances) settings.future_instances = PostprocessOptions::FLOW_WARP;
  if (Status s = AddEvaluationNodes(&config, &settings); !s.ok()) {
    std::cerr << who << ": " << graph_path << ": " << s.message() << "\n";
    return 2;
  }
  int code = ExecuteRun(who, config, graph_path, out, params, ranks, options.resume);
  if (code >= 128) {  // cut short (a signal after the last sample leaves a whole run: it is scored)
    // The metrics sink closed over the samples that finished: a metrics.json of those would
    // read as the split's. The instance maps and labels of the finished samples stay.
    std::error_code ignored;
    for (const char* name : {"metrics.json", "metrics.md"}) {
      std::filesystem::remove(std::filesystem::path(out) / ShardedName(name, shard), ignored);
    }
    std::cerr << who << ": no metrics.json for an interrupted run; `tbp metrics --pred " << out << "/instances --gt "
              << out << "/labels` scores the samples that finished\n";
    return code;
  }
  if (code == 2) return code;  // refused before any sample ran: there are no shards to merge
  if (launched && !ranks->group->is_main()) return code;
  if (launched) {
    StatusOr<MetricsMerge> merged = MergeShardMetrics({out}, out, ranks->group->world_size());
    if (!merged.ok()) {
      std::cerr << who << ": merging the shards' metrics: " << merged.status().message() << "\n";
      return 1;
    }
    for (int missing : merged->missing_shards) std::cerr << who << ": shard " << missing << " wrote no metrics\n";
    if (!merged->missing_shards.empty() && code == 0) code = 1;
  }
  if (options.visualize && (code == 0 || code == 3)) {
    VisualizeArgs pictures;
    pictures.dataroot = ParamOf(params, "dataroot", "");
    pictures.version = ParamOf(params, "version", "v1.0-trainval");
    pictures.split = ParamOf(params, "split", "");
    pictures.pred = (std::filesystem::path(out) / "instances").string();
    pictures.gt = (std::filesystem::path(out) / "labels").string();
    pictures.out = (std::filesystem::path(out) / "pictures").string();
    pictures.resolution = settings.resolution;
    pictures.video = true;
    if (const int drawn = VisualizeMain(pictures); drawn != 0) return drawn;
  }
  // After a merge rank 0 holds the whole metrics.md; a --shard job its own shard's.
  const std::filesystem::path md =
      std::filesystem::path(out) / (launched ? "metrics.md" : ShardedName("metrics.md", shard));
  if (std::ifstream table(md); table) {
    if (options.print_table) {
      std::stringstream text;
      text << table.rdbuf();
      std::cout << text.str();
    }
    std::cout
        << "metrics: "
        << (std::filesystem::path(out) / (launched ? "metrics.json" : ShardedName("metrics.json", shard))).string()
        << ", " << md.string() << "\n";
  } else if (code == 0) {
    std::cerr << who << ": the run wrote no " << md.string() << "\n";
    return 1;
  }
  return code;
}

void AddEvalCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("eval", "Run a TBP-Former graph and score it (post-processing, labels, IoU/VPQ)");
  static EvalArgs args;
  GraphFlagTexts texts;
  texts.graph = "TBP-Former graph config (.pbtxt)";
  AddGraphFlags(cmd, &args.sources, texts);
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_option("--warp", args.warp, "Future labels into the present: fiery (protocol) or rigid")
      ->capture_default_str();
  cmd->add_option("--future-instances", args.future_instances,
                  "Future instances: per-frame (FIERY's decoding, the protocol) or flow-warp (the present "
                  "instances moved by the predicted flow; docs/evaluation.md)")
      ->capture_default_str();
  cmd->add_flag("--profile", args.profile, "Profile per-stage latency");
  cmd->add_flag("--visualize", args.visualize, "Also draw DIR/pictures/<token>.png and a video per scene");
  cmd->add_flag("--resume", args.resume,
                "Go on with the eval in --out: skip the scenes it finished; metrics.json covers both parts");
  AddParamFlag(cmd, &args.params);
  AddRankOptions(cmd, &args.rank_args, /*with_shard=*/true);
  AddParamShorthands(cmd, &args.params);
  cmd->callback([exit_code] { *exit_code = EvalMain(args); });
}

}  // namespace tbp::app
