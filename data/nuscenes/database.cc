#include "data/nuscenes/database.h"

#include <filesystem>

#include "data/nuscenes/consistency_checks.h"
#include "data/nuscenes/file_checks.h"
#include "data/nuscenes/table_loader.h"

namespace tbp::nuscenes {
namespace {

constexpr size_t kProblemsShown = 20;

Status ProblemsError(const std::string& root, const std::vector<Problem>& problems) {
  return InvalidArgumentError(StrCat() << "cannot load nuScenes " << root << ": " << problems.size() << " problem(s):\n"
                                       << FormatProblems(problems, kProblemsShown) << "\n(`tbp check` lists them all)");
}

}  // namespace

StatusOr<std::unique_ptr<Database>> Database::Load(const std::string& dataroot, const std::string& version) {
  std::unique_ptr<Database> db(new Database());
  db->dataroot_ = dataroot;
  db->version_ = version;
  const std::string root = (std::filesystem::path(dataroot) / version).string();
  std::vector<Problem> problems;
  if (!LoadTables(dataroot, version, &db->tables_, &problems)) {
    return NotFoundError(StrCat() << "cannot load nuScenes " << root << ": " << problems[0].message);
  }
  // Type problems first: consistency findings on rows with defaulted fields would only
  // repeat them.
  if (!problems.empty()) return ProblemsError(root, problems);
  db->index_.Build(db->tables_, &problems);
  db->sensors_ = CheckConsistency(db->tables_, db->index_, &problems);
  if (!problems.empty()) return ProblemsError(root, problems);
  TBP_RETURN_IF_ERROR(db->Build());
  return db;
}

// Everything below may trust the links: CheckConsistency found no problem.
Status Database::Build() {
  const Tables& t = tables_;
  scene_samples_.resize(t.scene.size());
  sample_scene_.assign(t.sample.size(), kNoRow);
  sample_position_.assign(t.sample.size(), -1);
  for (size_t s = 0; s < t.scene.size(); ++s) {
    auto [it, inserted] = scene_by_name_.emplace(t.scene[s].name, static_cast<Row>(s));
    if (!inserted) {
      return InvalidArgumentError(StrCat() << "scene " << t.Str(t.scene[s].token) << " name: '" << t.scene[s].name
                                           << "' is also the name of scene " << t.Str(t.scene[it->second].token));
    }
    std::vector<Row>& order = scene_samples_[s];
    order.reserve(t.scene[s].nbr_samples);
    for (Row r = index_.Find(Table::kSample, t.scene[s].first_sample_token);
         r != kNoRow && order.size() < t.sample.size(); r = index_.Find(Table::kSample, t.sample[r].next)) {
      sample_scene_[r] = static_cast<Row>(s);
      sample_position_[r] = static_cast<int>(order.size());
      order.push_back(r);
    }
  }
  sample_annotations_.resize(t.sample.size());
  for (size_t a = 0; a < t.sample_annotation.size(); ++a) {
    sample_annotations_[index_.Find(Table::kSample, t.sample_annotation[a].sample_token)].push_back(
        static_cast<Row>(a));
  }
  return OkStatus();
}

Row Database::Find(Table table, std::string_view token) const {
  TokenId id;
  if (token.empty() || !tables_.tokens.Find(token, &id)) return kNoRow;
  return index_.Find(table, id);
}

Row Database::FindSceneByName(std::string_view name) const {
  auto it = scene_by_name_.find(name);
  return it == scene_by_name_.end() ? kNoRow : it->second;
}

CameraFrame Database::Camera(Row sample, int camera) const {
  const SampleData& sd = tables_.sample_data[sensors_[sample].cameras[camera]];
  CameraFrame f;
  f.channel = kCameraChannels[camera];
  f.sample_data = &sd;
  f.calibrated_sensor = &tables_.calibrated_sensor[index_.Find(Table::kCalibratedSensor, sd.calibrated_sensor_token)];
  f.ego_pose = &tables_.ego_pose[index_.Find(Table::kEgoPose, sd.ego_pose_token)];
  return f;
}

const EgoPose& Database::LidarEgoPose(Row sample) const {
  return tables_.ego_pose[index_.Find(Table::kEgoPose, Lidar(sample).ego_pose_token)];
}

AnnotationView Database::Annotation(Row annotation) const {
  AnnotationView v;
  v.annotation = &tables_.sample_annotation[annotation];
  v.instance = &tables_.instance[index_.Find(Table::kInstance, v.annotation->instance_token)];
  v.category = tables_.category[index_.Find(Table::kCategory, v.instance->category_token)].name;
  const Row vis = index_.Find(Table::kVisibility, v.annotation->visibility_token);
  if (vis != kNoRow) v.visibility_level = tables_.visibility[vis].level;
  return v;
}

StatusOr<std::string> Database::FilePath(const SampleData& sd) const {
  auto path = DataFilePath(dataroot_, sd.filename);
  if (!path.ok()) return path.status().WithPrefix("sample_data '" + std::string(Str(sd.token)) + "'");
  return path;
}

}  // namespace tbp::nuscenes
