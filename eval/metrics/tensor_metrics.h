// The metrics of eval/metrics/bev_metrics.h on tensors, as the graph and `tbp metrics` hold
// them: any integer (or bool) dtype for the instance and class maps, raw probabilities or
// classes for the hd map.
#pragma once

#include <ATen/core/Tensor.h>

#include "core/status.h"
#include "eval/metrics/bev_metrics.h"

namespace tbp::eval {

// OK when the four maps are [T, X, Y] of one shape with integer (or bool) dtypes; else an
// InvalidArgument naming the map.
Status ValidateSample(const at::Tensor& pred_instance, const at::Tensor& pred_segmentation,
                      const at::Tensor& gt_instance, const at::Tensor& gt_segmentation);

// ScoreSample of bev_metrics.h on tensors. Throws c10::Error where ValidateSample fails.
MetricCounts ScoreSample(const at::Tensor& pred_instance, const at::Tensor& pred_segmentation,
                         const at::Tensor& gt_instance, const at::Tensor& gt_segmentation,
                         const MetricOptions& options);

// HD-map counts from [2, X, Y] maps (drivable, lane); a cell is "on" where the value is
// nonzero, or > 0.5 for floating maps (so raw probabilities can be scored). Throws
// c10::Error on mismatched shapes.
MetricCounts ScoreHdMap(const at::Tensor& pred_hdmap, const at::Tensor& gt_hdmap, const MetricOptions& options);

}  // namespace tbp::eval
