#include "train/training_example.h"

#include <cmath>
#include <random>

#include "data/images/image_ops.h"
#include "data/labels/ego_motion.h"
#include "data/labels/label_tensors.h"
#include "data/nuscenes/pose.h"
#include "data/nuscenes/splits.h"
#include "data/nuscenes/windows.h"
#include "geometry/matrix_tensor.h"

namespace tbp::train {
namespace {

Eigen::Matrix4d RotationZ(double radians) {
  Eigen::Matrix4d r = Eigen::Matrix4d::Identity();
  r.topLeftCorner<3, 3>() = Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return r;
}

StatusOr<images::ResizeCrop> PlanFor(int image_width, int image_height, int width, int height, const CameraCrop& crop) {
  TBP_ASSIGN_OR_RETURN(images::ResizeCrop plan, images::PlanResizeCrop(image_width, image_height, width, height));
  if (crop.zoom == 1.0) return plan;
  const int base_top = plan.crop_top;
  plan.scale *= crop.zoom;
  plan.resized_width = static_cast<int>(std::lround(image_width * plan.scale));
  plan.resized_height = static_cast<int>(std::lround(image_height * plan.scale));
  plan.crop_left = static_cast<int>(std::lround(crop.left * (plan.resized_width - width)));
  // Stay at or below the graph's top cut, which drops the sky.
  const int min_top = std::min(static_cast<int>(std::lround(base_top * crop.zoom)), plan.resized_height - height);
  plan.crop_top = min_top + static_cast<int>(std::lround(crop.top * (plan.resized_height - height - min_top)));
  return plan;
}

}  // namespace

Batch Collate(const std::vector<TrainingExample>& examples) {
  TORCH_CHECK(!examples.empty(), "Collate: no examples");
  Batch batch;
  auto stack = [&](torch::Tensor TrainingExample::*field) {
    std::vector<torch::Tensor> parts;
    for (const TrainingExample& e : examples) parts.push_back(e.*field);
    return torch::stack(parts, 0);
  };
  for (const TrainingExample& e : examples) batch.tokens.push_back(e.token);
  batch.inputs.images = stack(&TrainingExample::images);
  batch.inputs.intrinsics = stack(&TrainingExample::intrinsics);
  batch.inputs.sensor_to_ego = stack(&TrainingExample::sensor_to_ego);
  batch.inputs.ego_to_global = stack(&TrainingExample::ego_to_global);
  batch.inputs.bev_to_global = stack(&TrainingExample::bev_to_global);
  batch.segmentation = stack(&TrainingExample::segmentation);
  batch.centerness = stack(&TrainingExample::centerness);
  batch.offset = stack(&TrainingExample::offset);
  batch.flow = stack(&TrainingExample::flow);
  batch.hdmap = stack(&TrainingExample::hdmap);
  return batch;
}

ExampleSource::ExampleSource(std::shared_ptr<const nuscenes::Database> db, ModelSpec spec,
                             AugmentationOptions augmentation)
    : db_(std::move(db)), spec_(std::move(spec)), augmentation_(std::move(augmentation)), maps_(db_->dataroot()) {}

StatusOr<std::vector<nuscenes::Row>> ExampleSource::SplitSamples(const std::string& split, int max_samples) const {
  TBP_ASSIGN_OR_RETURN(nuscenes::Splits splits, nuscenes::Splits::Load(db_->dataroot(), db_->version()));
  TBP_ASSIGN_OR_RETURN(std::vector<nuscenes::Row> scenes, nuscenes::SplitSceneRows(*db_, splits, split));
  std::vector<nuscenes::Row> samples =
      nuscenes::SamplesWithFullWindow(*db_, scenes, {spec_.frames, spec_.future_frames}).samples;
  if (max_samples > 0 && static_cast<int>(samples.size()) > max_samples) samples.resize(max_samples);
  return samples;
}

AugmentationDraw DrawAugmentation(const AugmentationOptions& options, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  AugmentationDraw draw;
  draw.bev_rotation_rad = (2.0 * unit(rng) - 1.0) * options.max_bev_rotation_deg() * M_PI / 180.0;
  if (options.max_zoom() > 0) {
    draw.crops.resize(nuscenes::kNumCameras);
    for (CameraCrop& c : draw.crops) {
      c.zoom = 1.0 + unit(rng) * options.max_zoom();
      c.left = unit(rng);
      c.top = unit(rng);
    }
  }
  return draw;
}

StatusOr<TrainingExample> ExampleSource::Load(nuscenes::Row sample, bool augment, uint64_t augment_seed) const {
  return Load(sample, augment ? DrawAugmentation(augmentation_, augment_seed) : AugmentationDraw());
}

StatusOr<TrainingExample> ExampleSource::Load(nuscenes::Row sample, const AugmentationDraw& draw) const {
  const nuscenes::Database& db = *db_;
  TrainingExample ex;
  ex.token = std::string(db.Str(db.sample(sample).token));
  TBP_ASSIGN_OR_RETURN(nuscenes::Window window, nuscenes::WindowOf(db, sample, {spec_.frames, spec_.future_frames}));
  std::vector<CameraCrop> crops = draw.crops;
  crops.resize(nuscenes::kNumCameras);
  const Eigen::Matrix4d turn = RotationZ(draw.bev_rotation_rad);

  const int frames = static_cast<int>(window.past.size());
  const int cams = nuscenes::kNumCameras;
  ex.images = torch::empty({frames, cams, 3, spec_.image_height, spec_.image_width});
  ex.intrinsics = torch::empty({frames, cams, 3, 3});
  ex.sensor_to_ego = torch::empty({frames, cams, 4, 4});
  ex.ego_to_global = torch::empty({frames, cams, 4, 4});
  ex.bev_to_global = torch::empty({frames, 4, 4}, torch::kDouble);
  for (int f = 0; f < frames; ++f) {
    const nuscenes::Row row = window.past[f];
    const nuscenes::EgoPose& lidar = db.LidarEgoPose(row);
    const Eigen::Matrix4d lidar_pose = nuscenes::EgoToGlobal(lidar).Matrix();
    ex.bev_to_global[f] = geometry::Matrix4dToTensor(geometry::YawOnly(lidar_pose * turn), torch::kDouble);
    for (int c = 0; c < cams; ++c) {
      const nuscenes::CameraFrame cam = db.Camera(row, c);
      TBP_ASSIGN_OR_RETURN(const std::string path, db.FilePath(*cam.sample_data));
      TBP_ASSIGN_OR_RETURN(cv::Mat image, images::ReadCameraImage(path));
      TBP_ASSIGN_OR_RETURN(images::ResizeCrop plan,
                           PlanFor(image.cols, image.rows, spec_.image_width, spec_.image_height, crops[c]));
      const std::array<double, 9> adjusted =
          images::PreparedIntrinsics(cam.calibrated_sensor->camera_intrinsic, cam.sample_data->width, image.cols, plan);
      ex.images[f][c] = images::PrepareImage(image, plan, spec_.mean, spec_.std);
      for (int i = 0; i < 9; ++i) ex.intrinsics[f][c][i / 3][i % 3] = adjusted[i];
      ex.sensor_to_ego[f][c] =
          geometry::Matrix4dToTensor(nuscenes::SensorToEgo(*cam.calibrated_sensor).Matrix(), torch::kFloat);
      ex.ego_to_global[f][c] = geometry::Matrix4dToTensor(nuscenes::EgoToGlobal(*cam.ego_pose).Matrix(), torch::kFloat);
    }
  }

  std::vector<labels::LabelFrame> label_frames = labels::WindowFrames(db, window);
  for (labels::LabelFrame& lf : label_frames) lf.ego_pose = lf.ego_pose * turn;
  labels::LabelOptions label_options;
  label_options.grid = spec_.grid;
  const int present = frames - 1;
  TBP_ASSIGN_OR_RETURN(labels::SampleLabelTensors l, labels::BuildLabelTensors(label_frames, present, label_options));
  ex.segmentation = l.segmentation.to(torch::kLong);
  ex.centerness = l.centerness;
  ex.offset = l.offset;
  ex.flow = l.flow;
  TBP_ASSIGN_OR_RETURN(auto map, maps_.ForSample(db, sample));
  ex.hdmap = labels::RasterizeMapTensor(*map, label_frames[present].ego_pose, spec_.grid).to(torch::kFloat);
  return ex;
}

}  // namespace tbp::train
