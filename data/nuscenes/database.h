// Database: a loaded nuScenes root, indexed for the pipeline.
//
// Contract:
//  - Load(dataroot, version) reads the 13 tables of <dataroot>/<version>/ (one record's
//    DOM at a time) and validates them with the checker's table checks (everything of
//    checker.h except the file checks, which would stat millions of files; images are
//    read lazily and their decoder reports a missing file). Any problem fails the load:
//    the error lists the first 20 (table, token, field) and points to `tbp check`, so the
//    views below can trust every link. A missing version folder is NotFound; malformed
//    JSON names <file>:<line>:<col>; a missing table names its file.
//  - Views: per scene the key-frame samples in next-chain order; per sample the 6 camera
//    key frames in kCameraChannels order with calibrated_sensor and ego_pose, the
//    LIDAR_TOP key frame whose ego pose defines the BEV frame, and the annotations with
//    instance, category name and visibility level. Rows (Row) index Tables' vectors.
//    Sweeps (sample_data with is_key_frame false) are loaded and checked with the rest, but
//    no view returns one: a sample's view is the same whether or not the root has sweeps.
//  - Thread-safety: const after Load; any number of readers.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/status.h"
#include "data/nuscenes/channels.h"
#include "data/nuscenes/key_frames.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

struct CameraFrame {
  std::string_view channel;
  const SampleData* sample_data = nullptr;
  const CalibratedSensor* calibrated_sensor = nullptr;  // intrinsic, sensor -> ego
  const EgoPose* ego_pose = nullptr;                    // ego -> global at the image's time
};

struct AnnotationView {
  const SampleAnnotation* annotation = nullptr;
  const Instance* instance = nullptr;
  std::string_view category;          // e.g. "vehicle.car"
  std::string_view visibility_level;  // "v0-40" .. "v80-100", or "" when not annotated
};

class Database {
 public:
  static StatusOr<std::unique_ptr<Database>> Load(const std::string& dataroot, const std::string& version);

  const std::string& dataroot() const { return dataroot_; }
  const std::string& version() const { return version_; }
  const Tables& tables() const { return tables_; }
  std::string_view Str(TokenId id) const { return tables_.Str(id); }
  // The row of `token` in `table`, or kNoRow.
  Row Find(Table table, std::string_view token) const;

  // Scenes, in file order.
  size_t scene_count() const { return tables_.scene.size(); }
  const Scene& scene(Row scene) const { return tables_.scene[scene]; }
  Row FindSceneByName(std::string_view name) const;
  const std::vector<Row>& SceneSamples(Row scene) const { return scene_samples_[scene]; }

  // Samples.
  size_t sample_count() const { return tables_.sample.size(); }
  const Sample& sample(Row sample) const { return tables_.sample[sample]; }
  Row SceneOf(Row sample) const { return sample_scene_[sample]; }
  int PositionInScene(Row sample) const { return sample_position_[sample]; }
  // camera in [0, kNumCameras), kCameraChannels order.
  CameraFrame Camera(Row sample, int camera) const;
  const SampleData& Lidar(Row sample) const { return tables_.sample_data[sensors_[sample].lidar]; }
  // The BEV frame of the sample (FIERY): the ego pose of its LIDAR_TOP key frame.
  const EgoPose& LidarEgoPose(Row sample) const;
  const std::vector<Row>& SampleAnnotations(Row sample) const { return sample_annotations_[sample]; }
  AnnotationView Annotation(Row annotation) const;

  // <dataroot>/<filename> of a sample_data row (the image or point cloud; not read here);
  // InvalidArgument naming the row's token when the filename could lead out of the dataroot
  // (DataFilePath, file_checks.h).
  StatusOr<std::string> FilePath(const SampleData& sd) const;

 private:
  Database() = default;
  Status Build();

  std::string dataroot_, version_;
  Tables tables_;
  TableIndex index_;
  std::vector<SampleSensors> sensors_;           // per sample
  std::vector<std::vector<Row>> scene_samples_;  // per scene
  std::vector<Row> sample_scene_;                // per sample
  std::vector<int> sample_position_;             // per sample: index in its scene
  std::vector<std::vector<Row>> sample_annotations_;
  std::unordered_map<std::string_view, Row> scene_by_name_;
};

}  // namespace tbp::nuscenes
