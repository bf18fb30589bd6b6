#include "data/synthetic/generator.h"

#include <chrono>
#include <filesystem>
#include <map>
#include <vector>

#include <opencv2/core.hpp>

#include "data/synthetic/camera_rig.h"
#include "data/synthetic/location.h"
#include "data/synthetic/map_writer.h"
#include "data/synthetic/scene_writer.h"
#include "data/synthetic/splits.h"
#include "data/synthetic/tables.h"

namespace tbp::synthetic {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

// Where the scenes go: the locations they alternate between, their names and splits, and when
// they start.
struct DatasetPlan {
  int num_locations = 0;
  std::vector<Location> locations;
  std::vector<ScenePlan> scenes;
  int64_t base_us = 0;  // the first scene's start
  int64_t gap_us = 0;   // between two scenes' starts
};

// What every scene of the dataset shares while it is written.
struct DatasetContext {
  const GeneratorOptions& options;
  const std::string& root;
  const TokenFactory& tokens;
  const std::vector<CameraModel>& rig;
  NuScenesTables& tables;
  const DatasetPlan& plan;
};

// What the written scenes add up to: the summary's counts, their manifest entries, and each
// location's logs for its map record.
struct SceneTotals {
  GenerateSummary summary;
  Json manifest_scenes = Json::array();
  std::map<int, Json> logs_by_location;
};

Status CreateOutputFolders(const std::string& root, const std::string& table_root) {
  try {
    fs::create_directories(table_root);
    fs::create_directories(root + "/maps/expansion");
  } catch (const fs::filesystem_error& e) {
    return NotFoundError(StrCat() << "--out: cannot create " << table_root << ": " << e.what());
  }
  return OkStatus();
}

// The rig's camera channels, then LIDAR_TOP: the sensor table's rows.
std::vector<std::string> SensorChannels(const std::vector<CameraModel>& rig) {
  std::vector<std::string> channels;
  for (const CameraModel& c : rig) channels.push_back(c.channel);
  channels.push_back("LIDAR_TOP");
  return channels;
}

DatasetPlan PlanDataset(const GeneratorOptions& options, const Rng& rng) {
  DatasetPlan plan;
  plan.num_locations = std::min(options.num_scenes, 2);
  for (int i = 0; i < plan.num_locations; ++i) plan.locations.push_back(MakeLocation(i, rng));

  plan.scenes = PlanScenes(options.num_scenes, options.version);
  // Scenes an hour apart (or more for long scenes), from a seed-dependent start in 2018.
  plan.base_us = 1533110400LL * 1000000 + static_cast<int64_t>(Mix64(options.seed) % 86400) * 1000000;
  plan.gap_us = std::max<int64_t>(3600LL * 1000000, (options.samples_per_scene + 120) * kKeyframeIntervalUs);
  return plan;
}

SceneSpec MakeSceneSpec(const DatasetContext& ctx, int s) {
  const GeneratorOptions& options = ctx.options;
  SceneSpec spec;
  spec.index = s;
  spec.name = ctx.plan.scenes[s].name;
  spec.location = &ctx.plan.locations[s % ctx.plan.num_locations];
  spec.num_samples = options.samples_per_scene;
  spec.start_timestamp_us = ctx.plan.base_us + s * ctx.plan.gap_us;
  spec.seed = options.seed;
  spec.jpeg_quality = options.jpeg_quality;
  spec.sweeps = options.sweeps;
  spec.camera_delays = options.camera_delays;
  return spec;
}

// Scene s's log for its location's map, its counts for the summary and its manifest entry.
void AddToTotals(const DatasetContext& ctx, int s, const SceneSpec& spec, const SceneResult& r, SceneTotals* totals) {
  auto& logs = totals->logs_by_location[s % ctx.plan.num_locations];
  if (logs.is_null()) logs = Json::array();
  logs.push_back(r.log_token);
  GenerateSummary& summary = totals->summary;
  summary.scenes++;
  summary.samples += r.samples;
  summary.annotations += r.annotations;
  summary.instances += r.instances;
  summary.images += r.samples * static_cast<int>(ctx.rig.size()) + r.sweep_images;
  summary.sweeps += r.sweeps;
  totals->manifest_scenes.push_back({{"name", spec.name},
                                     {"token", r.scene_token},
                                     {"location", spec.location->name},
                                     {"split", ctx.plan.scenes[s].val ? "val" : "train"},
                                     {"instances", r.instances},
                                     {"annotations", r.annotations},
                                     {"sweeps", r.sweeps},
                                     {"samples", r.manifest}});
}

SceneReport MakeSceneReport(const DatasetContext& ctx, int s, const SceneSpec& spec, const SceneResult& r,
                            double seconds) {
  SceneReport rep;
  rep.index = s;
  rep.total = ctx.options.num_scenes;
  rep.name = spec.name;
  rep.location = spec.location->name;
  rep.samples = r.samples;
  rep.annotations = r.annotations;
  rep.instances = r.instances;
  rep.sweeps = r.sweeps;
  rep.seconds = seconds;
  return rep;
}

// Scene s: its files and records, its share of the totals, then its report to `on_scene`.
Status GenerateScene(const DatasetContext& ctx, int s, const std::function<void(const SceneReport&)>& on_scene,
                     SceneTotals* totals) {
  const auto ts0 = std::chrono::steady_clock::now();
  const SceneSpec spec = MakeSceneSpec(ctx, s);
  TBP_ASSIGN_OR_RETURN(SceneResult r, WriteScene(spec, ctx.rig, ctx.root, ctx.tokens, ctx.tables));
  AddToTotals(ctx, s, spec, r, totals);
  if (on_scene) {
    on_scene(MakeSceneReport(ctx, s, spec, r,
                             std::chrono::duration<double>(std::chrono::steady_clock::now() - ts0).count()));
  }
  return OkStatus();
}

// Maps: one record per location, covering that location's logs.
Status WriteMaps(const DatasetContext& ctx, std::map<int, Json>* logs_by_location) {
  for (int i = 0; i < ctx.plan.num_locations; ++i) {
    const Location& loc = ctx.plan.locations[i];
    TBP_RETURN_IF_ERROR(WriteMapMask(*loc.net, ctx.root + "/" + loc.map_filename));
    TBP_RETURN_IF_ERROR(WriteJsonFile(ctx.root + "/maps/expansion/" + loc.name + ".json",
                                      BuildMapExpansion(*loc.net, loc.name, ctx.tokens)));
    ctx.tables.Add("map", {{"token", ctx.tokens.Make("map", i)},
                           {"log_tokens", (*logs_by_location)[i]},
                           {"category", "semantic_prior"},
                           {"filename", loc.map_filename}});
  }
  return OkStatus();
}

// synthetic_manifest.json: the options, the tables' sizes and the scenes' ground truth.
Json BuildManifest(const GeneratorOptions& options, const NuScenesTables& tables, const Json& manifest_scenes) {
  Json counts = Json::object();
  for (const char* t : kTableNames) counts[t] = tables.Table(t).size();
  return {{"generator", "tbp generate"},
          {"generator_version", kGeneratorVersion},
          {"version", options.version},
          {"seed", options.seed},
          {"image_size", Json::array({options.image_width, options.image_height})},
          {"samples_per_scene", options.samples_per_scene},
          {"sweeps", options.sweeps},
          {"camera_delays", options.camera_delays},
          {"annotation_range_m", kAnnotationRange},
          {"table_counts", counts},
          {"scenes", manifest_scenes}};
}

}  // namespace

Status ValidateOptions(const GeneratorOptions& o) {
  TBP_RET_CHECK(!o.out_dir.empty(), "--out: an output folder is required");
  TBP_RET_CHECK(!o.version.empty() && o.version.find('/') == std::string::npos && o.version != "." && o.version != "..",
                "--version: '" << o.version << "' is not a folder name (e.g. v1.0-mini)");
  TBP_RET_CHECK(o.num_scenes >= 1 && o.num_scenes <= 9999, "--scenes: must be in [1, 9999], got " << o.num_scenes);
  TBP_RET_CHECK(o.samples_per_scene >= 1 && o.samples_per_scene <= 1000,
                "--samples-per-scene: must be in [1, 1000], got " << o.samples_per_scene);
  TBP_RET_CHECK(o.image_width >= 16 && o.image_height >= 16 && o.image_width <= 8192 && o.image_height <= 8192,
                "--image-size: width and height must be in [16, 8192], got " << o.image_width << "x" << o.image_height);
  TBP_RET_CHECK(o.jpeg_quality >= 1 && o.jpeg_quality <= 100,
                "jpeg quality must be in [1, 100], got " << o.jpeg_quality);
  return OkStatus();
}

Status ParseImageSize(const std::string& text, const std::string& option, int* width, int* height) {
  const size_t x = text.find_first_of("xX");
  auto parse = [](const std::string& s, int* out) {
    if (s.empty() || s.size() > 5 || s.find_first_not_of("0123456789") != std::string::npos) return false;
    *out = std::stoi(s);
    return true;
  };
  if (x == std::string::npos || !parse(text.substr(0, x), width) || !parse(text.substr(x + 1), height) || *width < 16 ||
      *height < 16) {
    return InvalidArgumentError(StrCat() << option << ": expected WIDTHxHEIGHT with both >= 16 (e.g. "
                                         << "1600x900), got '" << text << "'");
  }
  return OkStatus();
}

StatusOr<GenerateSummary> GenerateDataset(const GeneratorOptions& options,
                                          const std::function<void(const SceneReport&)>& on_scene) {
  TBP_RETURN_IF_ERROR(ValidateOptions(options));
  const auto t0 = std::chrono::steady_clock::now();
  const std::string root = options.out_dir;
  const std::string table_root = root + "/" + options.version;
  TBP_RETURN_IF_ERROR(CreateOutputFolders(root, table_root));

  const TokenFactory tokens(options.seed);
  const Rng rng(options.seed);
  const std::vector<CameraModel> rig = MakeNuScenesRig(options.image_width, options.image_height);
  NuScenesTables tables(tokens);
  tables.AddStaticTables(SensorChannels(rig));
  const DatasetPlan plan = PlanDataset(options, rng);
  const DatasetContext ctx{options, root, tokens, rig, tables, plan};

  SceneTotals totals;
  // The renderer's parallel loops split rows across threads; each pixel's value does not
  // depend on the split, so output stays deterministic.
  for (int s = 0; s < options.num_scenes; ++s) TBP_RETURN_IF_ERROR(GenerateScene(ctx, s, on_scene, &totals));
  TBP_RETURN_IF_ERROR(WriteMaps(ctx, &totals.logs_by_location));

  TBP_RETURN_IF_ERROR(tables.WriteAll(table_root));
  TBP_RETURN_IF_ERROR(WriteJsonFile(table_root + "/splits.json", SplitsJson(plan.scenes)));
  TBP_RETURN_IF_ERROR(
      WriteJsonFile(root + "/synthetic_manifest.json", BuildManifest(options, tables, totals.manifest_scenes)));
  totals.summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return totals.summary;
}

}  // namespace tbp::synthetic
