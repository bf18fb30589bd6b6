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
  try {
    fs::create_directories(table_root);
    fs::create_directories(root + "/maps/expansion");
  } catch (const fs::filesystem_error& e) {
    return NotFoundError(StrCat() << "--out: cannot create " << table_root << ": " << e.what());
  }

  const TokenFactory tokens(options.seed);
  const Rng rng(options.seed);
  const std::vector<CameraModel> rig = MakeNuScenesRig(options.image_width, options.image_height);
  NuScenesTables tables(tokens);
  std::vector<std::string> channels;
  for (const CameraModel& c : rig) channels.push_back(c.channel);
  channels.push_back("LIDAR_TOP");
  tables.AddStaticTables(channels);

  const int num_locations = std::min(options.num_scenes, 2);
  std::vector<Location> locations;
  for (int i = 0; i < num_locations; ++i) locations.push_back(MakeLocation(i, rng));

  const std::vector<ScenePlan> plan = PlanScenes(options.num_scenes, options.version);
  // Scenes an hour apart (or more for long scenes), from a seed-dependent start in 2018.
  const int64_t base_us = 1533110400LL * 1000000 + static_cast<int64_t>(Mix64(options.seed) % 86400) * 1000000;
  const int64_t gap_us = std::max<int64_t>(3600LL * 1000000, (options.samples_per_scene + 120) * kKeyframeIntervalUs);

  GenerateSummary summary;
  Json manifest_scenes = Json::array();
  std::map<int, Json> logs_by_location;
  // The renderer's parallel loops split rows across threads; each pixel's value does not
  // depend on the split, so output stays deterministic.
  for (int s = 0; s < options.num_scenes; ++s) {
    const auto ts0 = std::chrono::steady_clock::now();
    SceneSpec spec;
    spec.index = s;
    spec.name = plan[s].name;
    spec.location = &locations[s % num_locations];
    spec.num_samples = options.samples_per_scene;
    spec.start_timestamp_us = base_us + s * gap_us;
    spec.seed = options.seed;
    spec.jpeg_quality = options.jpeg_quality;
    spec.sweeps = options.sweeps;
    spec.camera_delays = options.camera_delays;
    TBP_ASSIGN_OR_RETURN(SceneResult r, WriteScene(spec, rig, root, tokens, tables));
    auto& logs = logs_by_location[s % num_locations];
    if (logs.is_null()) logs = Json::array();
    logs.push_back(r.log_token);
    summary.scenes++;
    summary.samples += r.samples;
    summary.annotations += r.annotations;
    summary.instances += r.instances;
    summary.images += r.samples * static_cast<int>(rig.size()) + r.sweep_images;
    summary.sweeps += r.sweeps;
    manifest_scenes.push_back({{"name", spec.name},
                               {"token", r.scene_token},
                               {"location", spec.location->name},
                               {"split", plan[s].val ? "val" : "train"},
                               {"instances", r.instances},
                               {"annotations", r.annotations},
                               {"sweeps", r.sweeps},
                               {"samples", r.manifest}});
    if (on_scene) {
      SceneReport rep;
      rep.index = s;
      rep.total = options.num_scenes;
      rep.name = spec.name;
      rep.location = spec.location->name;
      rep.samples = r.samples;
      rep.annotations = r.annotations;
      rep.instances = r.instances;
      rep.sweeps = r.sweeps;
      rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts0).count();
      on_scene(rep);
    }
  }

  // Maps: one record per location, covering that location's logs.
  for (int i = 0; i < num_locations; ++i) {
    const Location& loc = locations[i];
    TBP_RETURN_IF_ERROR(WriteMapMask(*loc.net, root + "/" + loc.map_filename));
    TBP_RETURN_IF_ERROR(
        WriteJsonFile(root + "/maps/expansion/" + loc.name + ".json", BuildMapExpansion(*loc.net, loc.name, tokens)));
    tables.Add("map", {{"token", tokens.Make("map", i)},
                       {"log_tokens", logs_by_location[i]},
                       {"category", "semantic_prior"},
                       {"filename", loc.map_filename}});
  }

  TBP_RETURN_IF_ERROR(tables.WriteAll(table_root));
  TBP_RETURN_IF_ERROR(WriteJsonFile(table_root + "/splits.json", SplitsJson(plan)));

  Json counts = Json::object();
  for (const char* t : kTableNames) counts[t] = tables.Table(t).size();
  Json manifest = {{"generator", "tbp generate"},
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
  TBP_RETURN_IF_ERROR(WriteJsonFile(root + "/synthetic_manifest.json", manifest));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace tbp::synthetic
