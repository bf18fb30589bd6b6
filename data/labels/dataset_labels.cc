#include "data/labels/dataset_labels.h"

#include <filesystem>

#include "data/nuscenes/file_checks.h"
#include "data/nuscenes/pose.h"

namespace tbp::labels {

int VisibilityLevel(std::string_view level) {
  if (level == "v0-40") return 1;
  if (level == "v40-60") return 2;
  if (level == "v60-80") return 3;
  return 4;
}

std::vector<LabelFrame> WindowFrames(const nuscenes::Database& db, const nuscenes::Window& window) {
  std::vector<nuscenes::Row> rows = window.past;
  rows.insert(rows.end(), window.future.begin(), window.future.end());
  std::vector<LabelFrame> frames;
  for (nuscenes::Row sample : rows) {
    LabelFrame frame;
    const nuscenes::EgoPose& pose = db.LidarEgoPose(sample);
    frame.ego_pose = nuscenes::EgoToGlobal(pose).Matrix();
    for (nuscenes::Row a : db.SampleAnnotations(sample)) {
      const nuscenes::AnnotationView view = db.Annotation(a);
      LabelBox box;
      box.instance_token = std::string(db.Str(view.annotation->instance_token));
      box.category = std::string(view.category);
      box.visibility = VisibilityLevel(view.visibility_level);
      const auto& t = view.annotation->translation;
      const auto& s = view.annotation->size;
      box.center = {t[0], t[1], t[2]};
      box.wlh = {s[0], s[1], s[2]};
      box.rotation = geometry::QuaternionFromWxyz(view.annotation->rotation);
      frame.boxes.push_back(std::move(box));
    }
    frames.push_back(std::move(frame));
  }
  return frames;
}

StatusOr<std::shared_ptr<const MapLayers>> MapCache::ForSample(const nuscenes::Database& db, nuscenes::Row sample) {
  const nuscenes::Scene& scene = db.scene(db.SceneOf(sample));
  const nuscenes::Row log = db.Find(nuscenes::Table::kLog, db.Str(scene.log_token));
  if (log == nuscenes::kNoRow) return NotFoundError("scene " + std::string(scene.name) + " has no log");
  const std::string location(db.tables().log[log].location);
  // The location names a file under maps/expansion/: it must not lead out of the dataroot.
  if (auto problem = nuscenes::RelativePathProblem(location + ".json")) {
    return InvalidArgumentError(StrCat() << "log '" << db.Str(db.tables().log[log].token) << "': location '" << location
                                         << "': " << *problem);
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto it = loaded_.find(location); it != loaded_.end()) return it->second;
  const std::string path = (std::filesystem::path(dataroot_) / "maps" / "expansion" / (location + ".json")).string();
  TBP_ASSIGN_OR_RETURN(MapLayers layers, LoadMapExpansion(path));
  layers.location = location;
  auto shared = std::make_shared<const MapLayers>(std::move(layers));
  loaded_[location] = shared;
  return shared;
}

}  // namespace tbp::labels
