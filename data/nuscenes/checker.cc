#include "data/nuscenes/checker.h"

#include <set>

#include "data/nuscenes/consistency_checks.h"
#include "data/nuscenes/file_checks.h"
#include "data/nuscenes/image_checks.h"
#include "data/nuscenes/splits.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/table_loader.h"

namespace tbp::nuscenes {
namespace {

// splits.json, when the root has one: it must parse, and its custom splits must name scenes
// of the scene table (`tbp run --split` would refuse them later, after loading everything).
void CheckSplits(const std::string& dataroot, const std::string& version, const Tables& tables,
                 std::vector<Problem>* problems) {
  auto splits = Splits::Load(dataroot, version);
  if (!splits.ok()) {
    problems->push_back({"splits.json", "", "", splits.status().message()});
    return;
  }
  std::set<std::string_view> scenes;
  for (const Scene& scene : tables.scene) scenes.insert(scene.name);
  for (const std::string& name : splits->Names()) {
    if (!splits->IsCustom(name)) continue;
    const StatusOr<std::vector<std::string>> split_scenes = splits->Scenes(name);  // kept alive for the loop
    for (const std::string& scene : *split_scenes) {
      if (scenes.count(scene) == 0) {
        problems->push_back({"splits.json", name, "", "scene '" + scene + "' is not in the scene table"});
      }
    }
  }
}

CheckSummary Summarize(const Tables& t) {
  CheckSummary s;
  s.scenes = static_cast<int64_t>(t.scene.size());
  s.samples = static_cast<int64_t>(t.sample.size());
  s.annotations = static_cast<int64_t>(t.sample_annotation.size());
  for (const SampleData& sd : t.sample_data) ++(sd.is_key_frame ? s.key_frames : s.sweeps);
  return s;
}

}  // namespace

std::vector<Problem> CheckDataset(const std::string& dataroot, const std::string& version) {
  return CheckDataset(dataroot, version, ImageCheckOptions{});
}

std::vector<Problem> CheckDataset(const std::string& dataroot, const std::string& version,
                                  const ImageCheckOptions& options, CheckSummary* summary) {
  std::vector<Problem> problems;
  Tables tables;
  if (summary) *summary = CheckSummary{};
  if (!LoadTables(dataroot, version, &tables, &problems)) return problems;
  if (summary) *summary = Summarize(tables);
  TableIndex index;
  index.Build(tables, &problems);
  (void)CheckConsistency(tables, index, &problems);
  CheckFiles(dataroot, version, tables, index, &problems);
  CheckSplits(dataroot, version, tables, &problems);
  if (options.images) {
    const std::vector<size_t> rows = CameraImageRows(tables, index);
    if (options.on_images) options.on_images(static_cast<int64_t>(rows.size()));
    CheckImages(dataroot, tables, rows, options.threads, options.on_image, &problems);
  }
  return problems;
}

}  // namespace tbp::nuscenes
