// What one `tbp ablate` is: its command line, its variants (the base graph, then the base with
// each overlay, resolved), the training options every run shares, and the record of them in
// its folder (ablation_setup.json) that a --resume must match. Its own unit so that
// ablate_command.cc holds the running of the runs and the ranks' agreement alone.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "apps/tbp/ranks.h"
#include "core/graph_config.h"
#include "core/status.h"
#include "proto/graph.pb.h"
#include "train/train_options.pb.h"

namespace tbp::app {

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

// The training options of every run (--config, then --train-set) with the validation split
// set; a command line without --val-split takes the options' own. Errors are usage errors.
StatusOr<TrainOptions> LoadAblationOptions(AblateArgs* args);

// The variants in table order, each resolved and checked for every seed before any trains, so
// a bad overlay fails in seconds. Errors name the variant.
StatusOr<std::vector<Variant>> ResolveVariants(const AblateArgs& args);

// Rank 0's look at --out before the first run: writes the setup of a new ablation, or checks a
// resumed one, and the graphs its run folders were started with, against this command's.
// Empty = go on; otherwise why not.
std::string PrepareAblationFolder(const AblateArgs& args, const std::vector<Variant>& variants,
                                  const TrainOptions& options);

// DIR/<variant>/seed_<seed>/: one run's folder.
std::filesystem::path RunDir(const AblateArgs& args, const std::string& variant, long long seed);

// The variant's graph for seed offset k: every model part's first weights drawn with its
// own init seed + k.
StatusOr<GraphConfig> WithInitSeedOffset(GraphConfig config, int k);

// The variant's columns of its table row: name, overlay, BEV projection and temporal model.
nlohmann::json VariantIdentity(const Variant& v);

}  // namespace tbp::app
