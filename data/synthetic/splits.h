// Scene names and the custom split file.
//
// Contract: PlanScenes(n, version) names n scenes and assigns each to "train" or "val": every
// fifth scene (index % 5 == 4) is val, and when n >= 2 at least the last one is, so the split
// is about 80/20 and never has an empty val. For a "*mini" version with n <= 10 the names are
// the real mini_train / mini_val names (so the standard mini splits select the same scenes
// as splits.json); otherwise scene-0001, scene-0002, ... . SplitsJson() gives
// {"train": [...], "val": [...]} (the devkit's <version>/splits.json format), scene order kept.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tbp::synthetic {

struct ScenePlan {
  std::string name;
  bool val = false;
};

std::vector<ScenePlan> PlanScenes(int num_scenes, const std::string& version);
nlohmann::ordered_json SplitsJson(const std::vector<ScenePlan>& plan);

}  // namespace tbp::synthetic
