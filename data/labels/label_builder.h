// FIERY-protocol labels for one sample (docs/evaluation.md): the present frame and the
// future frames of its window, all expressed in the present LIDAR_TOP ego frame.
//
// Instance ids are assigned over the whole window (past frames too) by first appearance;
// each frame is rasterised in its own ego frame, gets its centre heatmap, offset and flow
// there, and frames after the present are then warped into the present frame with the
// cumulative inverse ego motion (nearest sampling; vector targets resampled, not rotated).
// The warp is FIERY's by default (`WarpMode::kFieryExact`, so numbers compare with the
// paper) or the corrected rigid one; they differ when the ego turns (grid_warp.h).
#pragma once

#include <vector>

#include "core/status.h"
#include "data/labels/grid_warp.h"
#include "data/labels/label_types.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

struct LabelOptions {
  geometry::BevGrid grid;
  WarpMode warp = WarpMode::kFieryExact;
  bool filter_invisible = true;
  double centre_sigma = 3.0;  // pixels
};

struct SampleLabels {
  LabelArray<uint8_t> segmentation;  // [F, rows, cols]   1 = vehicle
  LabelArray<int32_t> instance;      // [F, rows, cols]   0 = background
  LabelArray<float> centerness;      // [F, 1, rows, cols]
  LabelArray<float> offset;          // [F, 2, rows, cols] 255 = ignore
  LabelArray<float> flow;            // [F, 2, rows, cols] 255 = ignore
};

// `frames` is the whole window, oldest first; `present` indexes the present frame; the
// labels cover frames present .. end (F = frames.size() - present).
StatusOr<SampleLabels> BuildLabels(const std::vector<LabelFrame>& frames, int present, const LabelOptions& options);

}  // namespace tbp::labels
