// `tbp ablate --base G --overlay O1 [--overlay O2]... [--config TRAIN.pbtxt] [--train-set f=v]...
//  --dataroot D --version V --split TRAIN --val-split VAL --out DIR [--no-base]`:
// trains every variant (the base graph, then the base with each overlay) with the same
// training options, seed and step budget, evaluates each checkpoint on VAL with tbp eval's
// graph, and writes DIR/ablation.md and DIR/ablation.json: one row per variant in the layout
// of the paper's Tables 1 and 3 (IoU and VPQ at short and long range), plus the training
// cost. Each variant keeps its own folder DIR/<variant>/ (tbp train's files, eval/ inside).
// Exit codes: 0 all variants done; 1 a variant failed (the table lists the others); 2 bad
// command line or config.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "apps/tbp/commands.h"
#include "apps/tbp/training_job.h"
#include "core/graph_config.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;

struct AblateArgs {
  GraphSources base;
  std::vector<std::string> overlays;
  std::string config;
  std::vector<std::string> train_sets;
  std::string dataroot, version = "v1.0-trainval", split, val_split, out;
  bool no_base = false;
};

struct Variant {
  std::string name;     // folder and row name
  std::string overlay;  // empty for the base
};

// What a row shows, from the variant's files.
nlohmann::json VariantRow(const Variant& v, const GraphConfig& config, const fs::path& dir, double train_seconds,
                          int code) {
  nlohmann::json row = {
      {"variant", v.name}, {"overlay", v.overlay}, {"exit_code", code}, {"train_seconds", train_seconds}};
  for (const NodeConfig& node : config.node()) {
    if (node.node() == "PoseSyncNode") row["bev"] = "PoseSync";
    if (node.node() == "LiftSplatNode") row["bev"] = "Warp";
    if (node.node() == "TemporalModelNode") {
      auto options = UnpackNodeOptions(node);
      if (options.ok()) {
        const auto* field = (*options)->GetDescriptor()->FindFieldByName("impl");
        if (field != nullptr) row["temporal"] = (*options)->GetReflection()->GetString(**options, field);
      }
    }
  }
  std::ifstream metrics(dir / "eval" / "metrics.json");
  if (metrics) {
    const auto m = nlohmann::json::parse(metrics, nullptr, false);
    if (!m.is_discarded()) {
      for (const char* k : {"iou", "vpq", "vrq", "vsq", "hdmap_iou"}) row[k] = m[k];
      row["samples"] = m.value("num_samples", 0);
    }
  }
  std::string last;
  if (std::ifstream log(dir / "train_log.jsonl"); log) {
    for (std::string line; std::getline(log, line);) {
      if (!line.empty()) last = line;
    }
  }
  if (!last.empty()) {
    const auto j = nlohmann::json::parse(last, nullptr, false);
    if (!j.is_discarded()) {
      row["steps"] = j.value("step", 0);
      row["final_train_loss"] = j.value("loss", 0.0);
    }
  }
  return row;
}

std::string Percent(const nlohmann::json& row, const char* metric, const char* range) {
  if (!row.contains(metric) || !row[metric].contains(range)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << 100.0 * row[metric][range].get<double>();
  return s.str();
}

std::string MapPercent(const nlohmann::json& row, const char* layer) {
  if (!row.contains("hdmap_iou") || !row["hdmap_iou"].contains(layer)) return "-";
  return Percent(row["hdmap_iou"], layer, "long");
}

std::string Markdown(const nlohmann::json& rows, const std::string& val_split) {
  std::ostringstream md;
  md << "Evaluated on split `" << val_split
     << "` (vehicle IoU and VPQ x100, short = central 30 m, long = the whole "
        "grid; HD-map IoU x100 of drivable area and lanes over the whole grid).\n\n";
  md << "| Variant | BEV | Temporal | IoU Short | IoU Long | VPQ Short | VPQ Long | Drivable | Lane | Steps | Train "
        "min |\n";
  md << "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& row : rows) {
    md << "| " << row.value("variant", "") << " | " << row.value("bev", "-") << " | " << row.value("temporal", "-")
       << " | " << Percent(row, "iou", "short") << " | " << Percent(row, "iou", "long") << " | "
       << Percent(row, "vpq", "short") << " | " << Percent(row, "vpq", "long") << " | " << MapPercent(row, "drivable")
       << " | " << MapPercent(row, "lane") << " | " << row.value("steps", 0) << " | " << std::fixed
       << std::setprecision(1) << row.value("train_seconds", 0.0) / 60.0 << " |";
    if (row.value("exit_code", 0) != 0) md << " failed (exit " << row.value("exit_code", 0) << ")";
    md << "\n";
  }
  return md.str();
}

int AblateMain(AblateArgs args) {
  const auto dirs = DefaultPluginDirs();
  args.base.plugin_dirs.insert(args.base.plugin_dirs.end(), dirs.begin(), dirs.end());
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
  if (!args.no_base) variants.push_back({fs::path(args.base.graph_path).stem().string(), ""});
  for (const std::string& o : args.overlays) variants.push_back({fs::path(o).stem().string(), o});
  for (size_t i = 0; i < variants.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (variants[i].name == variants[j].name) {
        std::cerr << "tbp ablate: two variants are named '" << variants[i].name << "' (" << variants[j].overlay << ", "
                  << variants[i].overlay << "); rename one file\n";
        return 2;
      }
    }
  }
  // Resolve every variant before training any, so a bad overlay fails in seconds.
  std::vector<GraphConfig> configs;
  for (const Variant& v : variants) {
    GraphSources sources = args.base;
    if (!v.overlay.empty()) sources.overlay_paths.push_back(v.overlay);
    auto config = ResolveGraph(sources);
    if (!config.ok()) {
      std::cerr << "tbp ablate: variant '" << v.name << "': " << config.status().message() << "\n";
      return 2;
    }
    configs.push_back(*config);
  }
  nlohmann::json rows = nlohmann::json::array();
  int worst = 0;
  for (size_t i = 0; i < variants.size(); ++i) {
    const Variant& v = variants[i];
    const fs::path dir = fs::path(args.out) / v.name;
    std::cout << "tbp ablate: variant " << i + 1 << "/" << variants.size() << " '" << v.name << "'\n";
    TrainingJob job;
    job.graph = configs[i];
    job.graph_path = v.overlay.empty() ? args.base.graph_path : v.overlay;
    job.options = *options;
    job.dataroot = args.dataroot;
    job.version = args.version;
    job.split = args.split;
    job.out = dir.string();
    job.evaluate = false;  // one evaluation per variant, below
    const auto start = std::chrono::steady_clock::now();
    int code = RunTrainingJob("tbp ablate", job);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (code == 0) {
      EvalOptions eval;
      eval.print_table = false;
      code = ExecuteEval("tbp ablate", configs[i], job.graph_path, (dir / "eval").string(),
                         {"dataroot=" + args.dataroot, "version=" + args.version, "split=" + args.val_split,
                          "checkpoint=" + (dir / "checkpoint.pt").string()},
                         eval);
    }
    if (code != 0) worst = 1;
    rows.push_back(VariantRow(v, configs[i], dir, seconds, code));
    // Rewritten after every variant: a long ablation shows its table as it goes.
    std::ofstream(fs::path(args.out) / "ablation.json") << rows.dump(2) << "\n";
    std::ofstream(fs::path(args.out) / "ablation.md") << Markdown(rows, args.val_split);
  }
  std::cout << Markdown(rows, args.val_split) << "tables: " << (fs::path(args.out) / "ablation.md").string() << ", "
            << (fs::path(args.out) / "ablation.json").string() << "\n";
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
  cmd->callback([exit_code] { *exit_code = AblateMain(args); });
}

}  // namespace tbp::app
