// Labels as tensors, for the labels node, the trainer and `tbp labels`: the LibTorch side of
// data/labels/label_builder.h and map_expansion.h.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "core/status.h"
#include "data/labels/label_builder.h"
#include "data/labels/map_expansion.h"

namespace tbp::labels {

struct SampleLabelTensors {
  at::Tensor segmentation;  // uint8  [F, rows, cols]   1 = vehicle
  at::Tensor instance;      // int32  [F, rows, cols]   0 = background
  at::Tensor centerness;    // float32 [F, 1, rows, cols]
  at::Tensor offset;        // float32 [F, 2, rows, cols] 255 = ignore
  at::Tensor flow;          // float32 [F, 2, rows, cols] 255 = ignore
};

// Copies of the arrays, as uint8, int32 and float32 tensors of their shapes.
at::Tensor ToTensor(const LabelArray<uint8_t>& array);
at::Tensor ToTensor(const LabelArray<int32_t>& array);
at::Tensor ToTensor(const LabelArray<float>& array);

// BuildLabels, as tensors.
StatusOr<SampleLabelTensors> BuildLabelTensors(const std::vector<LabelFrame>& frames, int present,
                                               const LabelOptions& options);

// RasterizeMap, as a uint8 [2, rows, cols] tensor.
at::Tensor RasterizeMapTensor(const MapLayers& map, const Eigen::Matrix4d& ego_pose, const geometry::BevGrid& grid);

}  // namespace tbp::labels
