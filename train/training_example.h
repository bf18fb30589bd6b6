// Training examples: one sample of a loaded nuScenes root as the model's inputs (images,
// calibration, poses of the T+1 window frames) and the protocol's targets (present + T'
// future labels, HD map), with the paper's Table 4 augmentations when asked.
//
//   Images   decoded and prepared like ImageDecodeNode (resize to the model width, keep the
//            bottom rows, ImageNet normalisation), so training sees what the graph sees.
//   Frames   only samples with the full window (T+1 past, T' future key frames) train.
//   Camera   augmentation: per camera one random zoom in [1, 1 + max_zoom] and crop position,
//            the same for every frame of the window; the intrinsics follow.
//   BEV      augmentation: every frame's ego pose is turned by one angle about its z axis,
//            for the model's BEV frames and for the labels, so both stay exact.
//   Threads  ExampleSource::Load is const and safe from several threads (the database is
//            read-only; the map cache locks).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "data/labels/dataset_labels.h"
#include "data/nuscenes/database.h"
#include "train/train_options.pb.h"
#include "train/trainable_model.h"

namespace tbp::train {

struct TrainingExample {
  std::string token;
  // Inputs ([F, N, ...]; bev_to_global [F, 4, 4] double).
  torch::Tensor images, intrinsics, sensor_to_ego, ego_to_global, bev_to_global;
  // Targets, S = T' + 1 frames, present first.
  torch::Tensor segmentation;  // int64 [S, X, Y]
  torch::Tensor centerness;    // float [S, 1, X, Y]
  torch::Tensor offset, flow;  // float [S, 2, X, Y], 255 = ignore
  torch::Tensor hdmap;         // float [M, X, Y] 0/1
};

// One draw of the augmentations. A crop is the camera's zoom (1 = the graph's resize) and
// the crop position as a fraction of the free margin (left 0.5, top 1 = the graph's crop).
struct CameraCrop {
  double zoom = 1.0;
  double left = 0.5, top = 1.0;
};
struct AugmentationDraw {
  double bev_rotation_rad = 0.0;
  std::vector<CameraCrop> crops;  // per camera; empty = no camera augmentation
};
AugmentationDraw DrawAugmentation(const AugmentationOptions& options, uint64_t seed);

struct Batch {
  std::vector<std::string> tokens;
  ModelInputs inputs;
  torch::Tensor segmentation, centerness, offset, flow, hdmap;  // with a leading batch axis
};

// Stacks examples along a new batch axis.
Batch Collate(const std::vector<TrainingExample>& examples);

class ExampleSource {
 public:
  ExampleSource(std::shared_ptr<const nuscenes::Database> db, ModelSpec spec, AugmentationOptions augmentation);

  // The samples of `split` with a full window, in scene order (max 0 = all).
  StatusOr<std::vector<nuscenes::Row>> SplitSamples(const std::string& split, int max_samples) const;

  // `augment_seed` draws the augmentation (ignored when `augment` is false).
  StatusOr<TrainingExample> Load(nuscenes::Row sample, bool augment, uint64_t augment_seed) const;
  StatusOr<TrainingExample> Load(nuscenes::Row sample, const AugmentationDraw& draw) const;

  const nuscenes::Database& db() const { return *db_; }

 private:
  std::shared_ptr<const nuscenes::Database> db_;
  ModelSpec spec_;
  AugmentationOptions augmentation_;
  mutable labels::MapCache maps_;
};

}  // namespace tbp::train
