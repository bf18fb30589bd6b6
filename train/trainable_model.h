// The whole TBP-Former model of a graph as one differentiable function, for training.
//
// The graph runs the model as nodes, one sample and one camera or frame per task; training
// needs the same computation over a batch with gradients. TrainableModel builds every part
// exactly as the graph's nodes do (same options, same seeds: a seeded TrainableModel and a
// seeded `tbp run` hold identical weights) and chains them as the graph's streams do:
//
//   images -> backbone -> PoseSync (every frame into the present grid)   -> bev [B, F, C, X, Y]
//                      \> lift-splat (each frame in its own BEV frame) -> rigid warp to the present
//   bev -> map head (present frame) -> map_feat, map logits
//   bev, map_feat -> temporal model -> states [B, T'+1, C, X, Y] -> heads (raw logits)
//
// The graph's contract (which nodes, which options) is read from the config: the decode
// node's image size, the buffer's mode and frames, the temporal model's future frames.
#pragma once

#include <torch/torch.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "geometry/bev_grid.h"
#include "model/checkpoint.h"
#include "model/heads/bev_decoder.h"
#include "model/model_part.h"
#include "model/temporal/temporal_model.h"
#include "proto/graph.pb.h"

namespace tbp::train {

// What the data side must produce for a graph.
struct ModelSpec {
  int image_height = 0, image_width = 0;
  std::array<float, 3> mean{}, std{};
  int frames = 3;         // T + 1
  int future_frames = 4;  // T'
  geometry::BevGrid grid;
  bool warp = false;  // lift-splat + rigid BEV warp (the 'Warp' ablation) instead of PoseSync
};

// One batch of model inputs; F = T + 1 frames oldest first, N cameras.
struct ModelInputs {
  torch::Tensor images;         // float [B, F, N, 3, H, W], normalised
  torch::Tensor intrinsics;     // float [B, F, N, 3, 3] of the prepared image
  torch::Tensor sensor_to_ego;  // float [B, F, N, 4, 4]
  torch::Tensor ego_to_global;  // float [B, F, N, 4, 4]
  torch::Tensor bev_to_global;  // double [B, F, 4, 4]: each frame's BEV frame; the last is the present's
};

struct ModelOutputs {
  stages::BevHeadOutputs heads;  // raw: segmentation logits, centerness logits, offset, flow [B, T'+1, k, X, Y]
  torch::Tensor hdmap_logits;    // [B, M, X, Y]
};

class TrainableModel {
 public:
  // Errors name the node whose options do not build, or the part the graph lacks.
  static StatusOr<std::unique_ptr<TrainableModel>> Create(const GraphConfig& config);

  ModelOutputs Forward(const ModelInputs& inputs);

  const ModelSpec& spec() const { return spec_; }
  void Train(bool on);
  // The backbone's parameters and all others (they get different learning rates).
  std::vector<torch::Tensor> BackboneParameters() const;
  std::vector<torch::Tensor> OtherParameters() const;
  stages::CheckpointParts Parts() const;
  // Loads every part from a model checkpoint (tbp init-checkpoint / tbp train output).
  Status Load(const std::string& checkpoint);

 private:
  TrainableModel() = default;
  torch::Tensor EncodePoseSync(const std::vector<torch::Tensor>& levels, const ModelInputs& in);
  torch::Tensor EncodeWarp(const std::vector<torch::Tensor>& levels, const ModelInputs& in);

  ModelSpec spec_;
  std::vector<std::pair<std::string, stages::ModulePtr>> parts_;  // model order
  stages::ModulePtr backbone_, encoder_, map_head_, heads_;
  std::unique_ptr<stages::TemporalModel> temporal_;
  bool tiny_backbone_ = false;
  int lift_level_ = 0;
  bool warp_nearest_ = false;  // the buffer's WARP sampling
  double z_min_ = 0, z_max_ = 0;
  int anchors_ = 4;
  torch::Tensor pillars_;
};

}  // namespace tbp::train
