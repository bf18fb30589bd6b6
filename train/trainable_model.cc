#include "train/trainable_model.h"

#include <google/protobuf/message.h>

#include "core/graph_config.h"
#include "data/images/image_ops.h"
#include "data/labels/bev_warp.h"
#include "data/labels/ego_motion.h"
#include "geometry/bev_grid_options.h"
#include "geometry/matrix_tensor.h"
#include "model/backbone/resnet_fpn.h"
#include "model/backbone/tiny_backbone.h"
#include "model/graph_model.h"
#include "model/lift_splat/lift_splat.h"
#include "model/model_part.h"
#include "model/posesync/posesync_encoder.h"
#include "model/posesync/posesync_ops.h"
#include "stages/heads/heads_options.pb.h"
#include "stages/image_decode/image_decode_options.pb.h"
#include "stages/lift_splat/lift_splat_node.h"
#include "stages/lift_splat/lift_splat_options.pb.h"
#include "stages/posesync/posesync_node.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"
#include "stages/temporal_model/temporal_model_node.h"

namespace tbp::train {
namespace {

using stages::ModulePtr;

// The single node of `type` in the graph, with its typed options.
template <typename Options>
StatusOr<Options> OptionsOfOnly(const GraphConfig& config, const std::string& type, bool required, bool* found) {
  const NodeConfig* match = nullptr;
  for (const NodeConfig& node : config.node()) {
    if (node.node() != type) continue;
    TBP_RET_CHECK(match == nullptr, "graph '" << config.name() << "' has two " << type << " nodes ('" << match->name()
                                              << "', '" << node.name() << "'); training needs one");
    match = &node;
  }
  if (found != nullptr) *found = match != nullptr;
  if (match == nullptr) {
    TBP_RET_CHECK(!required, "graph '" << config.name() << "' has no " << type << " node; training needs one");
    return Options();
  }
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<google::protobuf::Message> message, UnpackNodeOptions(*match));
  Options options;
  options.CopyFrom(*message);
  return options;
}

}  // namespace

StatusOr<std::unique_ptr<TrainableModel>> TrainableModel::Create(const GraphConfig& config) {
  std::unique_ptr<TrainableModel> model(new TrainableModel());
  ModelSpec& spec = model->spec_;

  TBP_ASSIGN_OR_RETURN(auto decode, OptionsOfOnly<ImageDecodeOptions>(config, "ImageDecodeNode", true, nullptr));
  spec.image_height = decode.height();
  spec.image_width = decode.width();
  for (int c = 0; c < 3; ++c) {
    spec.mean[c] = decode.mean_size() == 3 ? decode.mean(c) : stages::kImageNetMean[c];
    spec.std[c] = decode.std_size() == 3 ? decode.std(c) : stages::kImageNetStd[c];
  }
  TBP_ASSIGN_OR_RETURN(auto buffer, OptionsOfOnly<TemporalBufferOptions>(config, "TemporalBufferNode", true, nullptr));
  spec.frames = buffer.frames();
  spec.warp = buffer.mode() == TemporalBufferOptions::WARP;
  model->warp_nearest_ = buffer.sampling() == TemporalBufferOptions::NEAREST;
  TBP_ASSIGN_OR_RETURN(auto temporal, OptionsOfOnly<TemporalModelOptions>(config, "TemporalModelNode", true, nullptr));
  spec.future_frames = temporal.future_frames();
  spec.grid = geometry::BevGridFrom(temporal.grid());
  TBP_RET_CHECK(temporal.past_frames() == spec.frames,
                "TemporalModelNode past_frames (" << temporal.past_frames() << ") differs from the buffer's frames ("
                                                  << spec.frames << ")");

  // Every part as its node builds it; the temporal model again through its implementation
  // (same seed, same weights) because training calls its Forward.
  TBP_ASSIGN_OR_RETURN(std::vector<stages::GraphModelPart> parts, stages::BuildGraphModel(config));
  for (const stages::GraphModelPart& p : parts) {
    if (p.part == "temporal") {
      TBP_RETURN_IF_ERROR(stages::RunSeeded("temporal", temporal.init().seed(), [&]() -> Status {
        TBP_ASSIGN_OR_RETURN(model->temporal_, stages::CreateTemporalModel(temporal));
        return OkStatus();
      }));
      model->parts_.emplace_back(p.part, model->temporal_->module());
      continue;
    }
    model->parts_.emplace_back(p.part, p.module);
    if (p.part == "backbone") model->backbone_ = p.module;
    if (p.part == "encoder") model->encoder_ = p.module;
    if (p.part == "map_head") model->map_head_ = p.module;
    if (p.part == "heads") model->heads_ = p.module;
  }
  for (auto [name, present] :
       {std::pair{"backbone", model->backbone_ != nullptr}, std::pair{"encoder", model->encoder_ != nullptr},
        std::pair{"map_head", model->map_head_ != nullptr}, std::pair{"temporal", model->temporal_ != nullptr},
        std::pair{"heads", model->heads_ != nullptr}}) {
    TBP_RET_CHECK(present, "graph '" << config.name() << "' has no node owning model part '" << name << "'");
  }
  model->tiny_backbone_ = std::dynamic_pointer_cast<stages::TinyBackboneImpl>(model->backbone_) != nullptr;

  if (spec.warp) {
    bool found = false;
    TBP_ASSIGN_OR_RETURN(auto lift, OptionsOfOnly<LiftSplatOptions>(config, "LiftSplatNode", true, &found));
    model->lift_level_ = lift.level();
    TBP_RET_CHECK(std::dynamic_pointer_cast<stages::LiftSplatImpl>(model->encoder_) != nullptr,
                  "the buffer is in WARP mode but the encoder is not a LiftSplatNode");
  } else {
    TBP_ASSIGN_OR_RETURN(auto posesync, OptionsOfOnly<PoseSyncOptions>(config, "PoseSyncNode", true, nullptr));
    stages::PillarOptions pillars;
    pillars.grid = geometry::BevGridFrom(posesync.grid());
    pillars.z_min = posesync.z_min();
    pillars.z_max = posesync.z_max();
    pillars.anchors = posesync.anchors();
    model->pillars_ = stages::PillarPoints(pillars);
    TBP_RET_CHECK(posesync.image_height() == spec.image_height && posesync.image_width() == spec.image_width,
                  "PoseSyncNode image size " << posesync.image_height() << "x" << posesync.image_width()
                                             << " differs from the decode size " << spec.image_height << "x"
                                             << spec.image_width);
  }
  model->Train(true);
  return model;
}

void TrainableModel::Train(bool on) {
  for (auto& [name, module] : parts_) module->train(on);
}

std::vector<torch::Tensor> TrainableModel::BackboneParameters() const { return backbone_->parameters(); }

std::vector<torch::Tensor> TrainableModel::OtherParameters() const {
  std::vector<torch::Tensor> out;
  for (const auto& [name, module] : parts_) {
    if (module == backbone_) continue;
    for (const torch::Tensor& p : module->parameters()) out.push_back(p);
  }
  return out;
}

stages::CheckpointParts TrainableModel::Parts() const {
  stages::CheckpointParts out;
  for (const auto& [name, module] : parts_) out.emplace_back(name, module.get());
  return out;
}

Status TrainableModel::Load(const std::string& checkpoint) {
  for (auto& [name, module] : parts_) TBP_RETURN_IF_ERROR(stages::LoadCheckpointPart(*module, checkpoint, name));
  return OkStatus();
}

ModelOutputs TrainableModel::Forward(const ModelInputs& in) {
  TORCH_CHECK(in.images.dim() == 6 && in.images.size(1) == spec_.frames, "TrainableModel: images must be [B, ",
              spec_.frames, ", N, 3, H, W], got ", in.images.sizes());
  const int64_t b = in.images.size(0), f = in.images.size(1), n = in.images.size(2);
  const torch::Tensor flat = in.images.reshape({b * f * n, 3, in.images.size(4), in.images.size(5)});
  const std::vector<torch::Tensor> levels =
      tiny_backbone_ ? std::dynamic_pointer_cast<stages::TinyBackboneImpl>(backbone_)->forward(flat)
                     : std::dynamic_pointer_cast<stages::ResNetFpnImpl>(backbone_)->forward(flat);
  const torch::Tensor bev = spec_.warp ? EncodeWarp(levels, in) : EncodePoseSync(levels, in);  // [B, F, C, X, Y]

  ModelOutputs out;
  const stages::HdMapOutputs map =
      std::dynamic_pointer_cast<stages::HdMapHeadImpl>(map_head_)->forward(bev.select(1, f - 1));
  out.hdmap_logits = map.logits;
  const torch::Tensor states = temporal_->Forward(bev, map.map_feat);
  out.heads = std::dynamic_pointer_cast<stages::BevHeadsImpl>(heads_)->forward(states);
  return out;
}

torch::Tensor TrainableModel::EncodePoseSync(const std::vector<torch::Tensor>& levels, const ModelInputs& in) {
  const int64_t b = in.images.size(0), f = in.images.size(1), n = in.images.size(2);
  auto encoder = std::dynamic_pointer_cast<stages::PoseSyncEncoderImpl>(encoder_);
  std::vector<torch::Tensor> feats;
  for (const torch::Tensor& level : levels) {
    feats.push_back(level.view({b * f, n, level.size(1), level.size(2), level.size(3)}));
  }
  // Every frame of sample i projects into sample i's present grid (PoseSync's one step).
  std::vector<torch::Tensor> projections;
  for (int64_t i = 0; i < b; ++i) {
    projections.push_back(stages::ProjectionMatrices(in.intrinsics[i], in.sensor_to_ego[i], in.ego_to_global[i],
                                                     in.bev_to_global[i][f - 1]));
  }
  auto [locations, mask] =
      stages::ProjectPillars(torch::cat(projections, 0), pillars_, spec_.image_height, spec_.image_width);
  const torch::Tensor bev = encoder->forward(feats, locations, mask);  // [B*F, C, X, Y]
  return bev.view({b, f, bev.size(1), bev.size(2), bev.size(3)});
}

torch::Tensor TrainableModel::EncodeWarp(const std::vector<torch::Tensor>& levels, const ModelInputs& in) {
  const int64_t b = in.images.size(0), f = in.images.size(1), n = in.images.size(2);
  auto lift = std::dynamic_pointer_cast<stages::LiftSplatImpl>(encoder_);
  const torch::Tensor& level = levels.at(lift_level_);
  const torch::Tensor feats = level.view({b * f, n, level.size(1), level.size(2), level.size(3)});
  // cam -> own BEV frame = inv(G_frame) * ego_to_global * sensor_to_ego, per camera.
  const torch::Tensor bev_from_global = torch::linalg_inv(in.bev_to_global.to(torch::kDouble));  // [B, F, 4, 4]
  const torch::Tensor cam_to_bev =
      torch::matmul(torch::matmul(bev_from_global.unsqueeze(2), in.ego_to_global.to(torch::kDouble)),
                    in.sensor_to_ego.to(torch::kDouble))
          .to(torch::kFloat)
          .reshape({b * f, n, 4, 4});
  const torch::Tensor own = lift->forward(feats, in.intrinsics.reshape({b * f, n, 3, 3}), cam_to_bev);
  const torch::Tensor per_frame = own.view({b, f, own.size(1), own.size(2), own.size(3)});
  // Past frames move into the present by the rigid warp the buffer's WARP mode applies.
  std::vector<torch::Tensor> samples;
  for (int64_t i = 0; i < b; ++i) {
    const Eigen::Matrix4d present_inv = geometry::TensorToMatrix4d(in.bev_to_global[i][f - 1]).inverse();
    std::vector<torch::Tensor> frames;
    for (int64_t t = 0; t < f; ++t) {
      if (t == f - 1) {
        frames.push_back(per_frame[i][t]);
        continue;
      }
      const labels::Pose6 motion =
          labels::MatrixToPose6(present_inv * geometry::TensorToMatrix4d(in.bev_to_global[i][t]));
      frames.push_back(
          labels::WarpBev(per_frame[i][t], motion, spec_.grid, labels::WarpMode::kRigid,
                          warp_nearest_ ? labels::WarpSampling::kNearest : labels::WarpSampling::kBilinear));
    }
    samples.push_back(torch::stack(frames, 0));
  }
  return torch::stack(samples, 0);
}

}  // namespace tbp::train
