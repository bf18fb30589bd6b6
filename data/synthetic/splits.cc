#include "data/synthetic/splits.h"

#include <cstdio>

namespace tbp::synthetic {
namespace {

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::vector<ScenePlan> PlanScenes(int num_scenes, const std::string& version) {
  static const char* kMiniTrain[] = {"scene-0061", "scene-0553", "scene-0655", "scene-0757",
                                     "scene-0796", "scene-1077", "scene-1094", "scene-1100"};
  static const char* kMiniVal[] = {"scene-0103", "scene-0916"};
  std::vector<ScenePlan> plan(num_scenes);
  for (int i = 0; i < num_scenes; ++i) plan[i].val = i % 5 == 4;
  if (num_scenes >= 2 && num_scenes < 5) plan.back().val = true;
  const bool mini_names = EndsWith(version, "mini") && num_scenes <= 10;
  int train_k = 0, val_k = 0;
  for (int i = 0; i < num_scenes; ++i) {
    if (mini_names) {
      plan[i].name = plan[i].val ? kMiniVal[val_k++] : kMiniTrain[train_k++];
    } else {
      char buf[32];
      std::snprintf(buf, sizeof(buf), "scene-%04d", i + 1);
      plan[i].name = buf;
    }
  }
  return plan;
}

nlohmann::ordered_json SplitsJson(const std::vector<ScenePlan>& plan) {
  nlohmann::ordered_json train = nlohmann::ordered_json::array();
  nlohmann::ordered_json val = nlohmann::ordered_json::array();
  for (const ScenePlan& p : plan) (p.val ? val : train).push_back(p.name);
  nlohmann::ordered_json out;
  out["train"] = std::move(train);
  out["val"] = std::move(val);
  return out;
}

}  // namespace tbp::synthetic
