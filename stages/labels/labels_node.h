// LabelsNode: FIERY-protocol ground truth for each sample, inside the graph (for `tbp eval`).
//
//   Inputs   SAMPLE  tbp.SampleRef  (NuScenesSourceNode)
//   Outputs  LABELS  Tensors        gt_segmentation uint8 [F, X, Y], gt_instance int32 [F, X, Y],
//                                   gt_hdmap uint8 [2, X, Y] (F = 1 + T', present first) -- or,
//                                   for a sample without the full window of T+1 past and T'
//                                   future key frames in its scene, no tensors at all (such
//                                   samples are predicted but not scored, as in FIERY).
//   Options  LabelsNodeOptions (grid, warp, visibility filter, window).
//   The labels are tbp labels' (data/labels/): the same frames, boxes, warp and rasteriser.
//   Concurrency: unlimited (the database is read-only after Open; map layers are cached
//   under a lock).
#pragma once

#include <memory>

#include "core/node.h"
#include "data/labels/dataset_labels.h"
#include "stages/labels/labels_options.pb.h"

namespace tbp::stages {

class LabelsNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kSample = "SAMPLE";
  static constexpr const char* kLabels = "LABELS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  LabelsNodeOptions options_;
  labels::LabelOptions label_options_;
  std::unique_ptr<nuscenes::Database> db_;
  std::unique_ptr<labels::MapCache> maps_;
};

}  // namespace tbp::stages
