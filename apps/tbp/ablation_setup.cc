// What one `tbp ablate` is and the check of its folder (ablation_setup.h).
#include "apps/tbp/ablation_setup.h"

#include <google/protobuf/text_format.h>

#include <fstream>
#include <sstream>

#include "apps/tbp/training_job.h"
#include "core/run_outputs.h"
#include "core/shard_outputs.h"

namespace tbp::app {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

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
      StatusOr<bool> same = IsResolvedConfig(saved.str(), *WithInitSeedOffset(v.config, k));
      if (!same.ok()) return std::string(same.status().message());
      if (!*same) {
        return "--resume: " + file.string() + " differs from variant '" + v.name +
               "' as its configs resolve now (a config file changed since that run started); resume with the "
               "configs it ran with, or choose another --out";
      }
    }
  }
  return "";
}

}  // namespace

StatusOr<TrainOptions> LoadAblationOptions(AblateArgs* args) {
  TBP_RET_CHECK(args->seeds >= 1, "--seeds must be at least 1 (got " << args->seeds << ")");
  TBP_ASSIGN_OR_RETURN(TrainOptions options, LoadTrainOptions(args->config, args->train_sets));
  if (args->val_split.empty()) args->val_split = options.val_split();
  TBP_RET_CHECK(!args->val_split.empty(),
                "no validation split: pass --val-split or set val_split in the training options");
  options.set_val_split(args->val_split);
  return options;
}

StatusOr<std::vector<Variant>> ResolveVariants(const AblateArgs& args) {
  std::vector<Variant> variants;
  if (!args.no_base) variants.push_back({fs::path(args.base.graph_path).stem().string(), "", {}});
  for (const std::string& o : args.overlays) variants.push_back({fs::path(o).stem().string(), o, {}});
  for (size_t i = 0; i < variants.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      TBP_RET_CHECK(variants[i].name != variants[j].name, "two variants are named '"
                                                              << variants[i].name << "' (" << variants[j].overlay
                                                              << ", " << variants[i].overlay << "); rename one file");
    }
  }
  for (Variant& v : variants) {
    GraphSources sources = args.base;
    if (!v.overlay.empty()) sources.overlay_paths.push_back(v.overlay);
    auto config = ResolveGraph(sources);
    Status seeded = config.ok() ? WithInitSeedOffset(*config, args.seeds - 1).status() : config.status();
    TBP_RET_CHECK(seeded.ok(), "variant '" << v.name << "': " << seeded.message());
    v.config = *config;
  }
  return variants;
}

std::string PrepareAblationFolder(const AblateArgs& args, const std::vector<Variant>& variants,
                                  const TrainOptions& options) {
  std::string problem = PrepareOutFolder(args, SetupRecord(args, options));
  if (problem.empty() && args.resume) problem = CheckRunGraphs(args, variants, options);
  return problem;
}

fs::path RunDir(const AblateArgs& args, const std::string& variant, long long seed) {
  return fs::path(args.out) / variant / ("seed_" + std::to_string(seed));
}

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

Json VariantIdentity(const Variant& v) {
  Json row = {{"variant", v.name}, {"overlay", v.overlay}};
  for (const NodeConfig& node : v.config.node()) {
    if (node.type() == "PoseSyncNode") row["bev"] = "PoseSync";
    if (node.type() == "LiftSplatNode") row["bev"] = "Warp";
    if (node.type() == "TemporalModelNode") {
      auto options = UnpackNodeOptions(node);
      if (options.ok() && *options) {
        const auto* field = (*options)->GetDescriptor()->FindFieldByName("impl");
        if (field != nullptr) row["temporal"] = (*options)->GetReflection()->GetString(**options, field);
      }
    }
  }
  return row;
}

}  // namespace tbp::app
