#include "stages/nuscenes_source/nuscenes_source_node.h"

#include <filesystem>
#include <sstream>
#include <unordered_set>

#include "core/distributed/launch_environment.h"
#include "core/registry.h"
#include "core/run_journal.h"
#include "core/shard_outputs.h"
#include "data/nuscenes/shards.h"
#include "data/nuscenes/splits.h"
#include "geometry/rigid_transform.h"
#include "proto/frame.pb.h"

namespace tbp::stages {
namespace {

// Keeps the samples of shard `shard` (whole scenes, balanced by sample count) and writes the
// plan of every shard into the run folder, so that a merge knows what each shard owed.
Status KeepShard(const nuscenes::Database& db, const dist::ShardSpec& shard, const std::string& output_dir,
                 std::vector<nuscenes::Row>* samples) {
  // A split lists each scene once and the samples follow it, so a scene's samples are
  // consecutive here (max_samples only cuts the tail).
  std::vector<nuscenes::Row> scenes;
  std::vector<int64_t> counts;
  std::vector<int> scene_index(samples->size());
  for (size_t i = 0; i < samples->size(); ++i) {
    const nuscenes::Row scene = db.SceneOf((*samples)[i]);
    if (scenes.empty() || scenes.back() != scene) {
      scenes.push_back(scene);
      counts.push_back(0);
    }
    scene_index[i] = static_cast<int>(scenes.size()) - 1;
    ++counts.back();
  }
  const std::vector<int> shard_of = nuscenes::AssignScenesToShards(counts, shard.count);
  std::vector<PlannedSample> plan;
  std::vector<nuscenes::Row> kept;
  for (size_t i = 0; i < samples->size(); ++i) {
    const int owner = shard_of[scene_index[i]];
    plan.push_back({std::string(db.Str(db.sample((*samples)[i]).token)),
                    std::string(db.Str(db.scene(scenes[scene_index[i]]).token)), owner});
    if (owner == shard.index) kept.push_back((*samples)[i]);
  }
  if (!output_dir.empty()) TBP_RETURN_IF_ERROR(WriteShardPlan(output_dir, shard.count, plan));
  *samples = std::move(kept);
  return OkStatus();
}

// A resumed run: drops every scene whose samples are all in `done` (one token per line).
// A scene with a sample not done stays whole, since each sample's window holds the frames
// before it. Every done token must be one of these samples: otherwise the run folder holds
// another split's (or dataroot's) run.
Status SkipDoneScenes(const nuscenes::Database& db, const std::string& done_lines,
                      std::vector<nuscenes::Row>* samples) {
  std::unordered_set<std::string> done;
  std::istringstream lines(done_lines);
  for (std::string token; std::getline(lines, token);) {
    if (!token.empty()) done.insert(token);
  }
  std::vector<nuscenes::Row> kept;
  size_t matched = 0;
  for (size_t begin = 0; begin < samples->size();) {
    const nuscenes::Row scene = db.SceneOf((*samples)[begin]);
    size_t end = begin;
    bool all_done = true;
    for (; end < samples->size() && db.SceneOf((*samples)[end]) == scene; ++end) {
      const bool is_done = done.count(std::string(db.Str(db.sample((*samples)[end]).token))) > 0;
      matched += is_done;
      all_done = all_done && is_done;
    }
    if (!all_done) kept.insert(kept.end(), samples->begin() + begin, samples->begin() + end);
    begin = end;
  }
  TBP_RET_CHECK(matched == done.size(), "--resume: " << done.size() - matched << " of the " << done.size()
                                                     << " samples the earlier run finished are not samples of this run "
                                                        "(resume with the same --dataroot, --version and --split)");
  *samples = std::move(kept);
  return OkStatus();
}

}  // namespace

NodeContract NuScenesSourceNode::Contract() {
  return NodeContract("Emits the samples of a nuScenes split in scene order, with their window.")
      .Output(kSample, kSampleRefType, "cameras, calibration, poses and window tokens")
      .Options<NuScenesSourceOptions>()
      .Serial();
}

Status NuScenesSourceNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<NuScenesSourceOptions>();
  if (options_.dataroot().empty()) options_.set_dataroot(ctx.params().Get("dataroot"));
  if (options_.version().empty()) options_.set_version(ctx.params().Get("version", "v1.0-trainval"));
  if (options_.split().empty()) options_.set_split(ctx.params().Get("split"));
  TBP_RET_CHECK(!options_.dataroot().empty(), "no dataroot: set the node's dataroot option or --dataroot");
  TBP_RET_CHECK(!options_.split().empty(), "no split: set the node's split option or --split");
  TBP_RET_CHECK(options_.past_frames() >= 1 && options_.future_frames() >= 0,
                "window sizes must be past >= 1, future >= 0");
  options_.set_dataroot(std::filesystem::absolute(options_.dataroot()).string());

  TBP_ASSIGN_OR_RETURN(db_, nuscenes::Database::Load(options_.dataroot(), options_.version()));
  TBP_ASSIGN_OR_RETURN(nuscenes::Splits splits, nuscenes::Splits::Load(options_.dataroot(), options_.version()));
  TBP_ASSIGN_OR_RETURN(std::vector<nuscenes::Row> scenes, nuscenes::SplitSceneRows(*db_, splits, options_.split()));
  samples_.clear();
  if (options_.require_full_window()) {
    nuscenes::WindowSpec spec{options_.past_frames(), options_.future_frames()};
    samples_ = nuscenes::SamplesWithFullWindow(*db_, scenes, spec).samples;
  } else {
    for (nuscenes::Row scene : scenes) {
      for (nuscenes::Row s : db_->SceneSamples(scene)) samples_.push_back(s);
    }
  }
  if (options_.max_samples() > 0 && static_cast<int>(samples_.size()) > options_.max_samples()) {
    samples_.resize(options_.max_samples());
  }
  // A sharded run (tbp run/eval under torchrun, or --shard I/N) keeps its share of scenes.
  if (const std::string shard = ctx.params().Get("shard"); !shard.empty()) {
    TBP_ASSIGN_OR_RETURN(const dist::ShardSpec spec, dist::ParseShard(shard));
    TBP_RETURN_IF_ERROR(KeepShard(*db_, spec, ctx.params().output_dir, &samples_));
  }
  if (ctx.params().Get(kResumeParam) == "1") {
    TBP_RETURN_IF_ERROR(SkipDoneScenes(*db_, ctx.params().Get(kResumeDoneParam), &samples_));
  }
  next_ = 0;
  return OkStatus();
}

std::vector<std::pair<std::string, std::string>> NuScenesSourceNode::PendingSamples() const {
  std::vector<std::pair<std::string, std::string>> pending;
  for (size_t i = next_; i < samples_.size(); ++i) {
    pending.emplace_back(std::string(db_->Str(db_->sample(samples_[i]).token)),
                         std::string(db_->Str(db_->scene(db_->SceneOf(samples_[i])).token)));
  }
  return pending;
}

Status NuScenesSourceNode::Process(ProcessContext& ctx) {
  if (next_ >= samples_.size()) return StopStatus();
  const nuscenes::Row row = samples_[next_++];
  const nuscenes::Sample& sample = db_->sample(row);
  const nuscenes::Scene& scene = db_->scene(db_->SceneOf(row));

  auto ref = std::make_shared<SampleRef>();
  ref->set_sample_token(std::string(db_->Str(sample.token)));
  ref->set_scene_token(std::string(db_->Str(scene.token)));
  ref->set_scene_name(std::string(scene.name));
  ref->set_index_in_scene(db_->PositionInScene(row));
  ref->set_dataroot(options_.dataroot());
  for (int c = 0; c < nuscenes::kNumCameras; ++c) {
    const nuscenes::CameraFrame cam = db_->Camera(row, c);
    CameraFrame* out = ref->add_camera();
    CameraCalibration* calib = out->mutable_calibration();
    calib->set_camera(std::string(cam.channel));
    for (double v : cam.calibrated_sensor->camera_intrinsic) calib->add_intrinsic(v);
    geometry::RigidToProto(cam.calibrated_sensor->translation, cam.calibrated_sensor->rotation,
                           calib->mutable_sensor_to_ego());
    geometry::RigidToProto(cam.ego_pose->translation, cam.ego_pose->rotation, calib->mutable_ego_to_global());
    calib->set_image_width(cam.sample_data->width);
    calib->set_image_height(cam.sample_data->height);
    out->set_image_path(std::string(cam.sample_data->filename));
  }
  const nuscenes::EgoPose& lidar_pose = db_->LidarEgoPose(row);
  geometry::RigidToProto(lidar_pose.translation, lidar_pose.rotation, ref->mutable_lidar_ego_to_global());

  PacketMeta& meta = ctx.mutable_meta();
  meta.set_sample_token(ref->sample_token());
  meta.set_scene_token(ref->scene_token());
  meta.set_index_in_scene(ref->index_in_scene());
  Packet packet = ctx.NewPacket();
  packet.message = std::move(ref);
  return ctx.Emit(kSample, std::move(packet));
}

TBP_REGISTER_NODE(NuScenesSourceNode);

}  // namespace tbp::stages
