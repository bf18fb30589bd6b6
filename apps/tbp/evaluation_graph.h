// The evaluation half of `tbp eval`, added to any TBP-Former graph:
//
//   <HeadsNode OUTPUTS> -> PostprocessNode -> TensorDumpNode (<out>/instances/<token>/
//                                          |   instance.npy, segmentation.npy: tbp labels' layout)
//                                          -> MetricsNode (PRED)
//   <NuScenesSourceNode SAMPLE> -> LabelsNode -> MetricsNode (GT)  -> <out>/metrics.json, .md
//                                            -> TensorDumpNode (<out>/labels/<token>/ instance,
//                                               segmentation, hdmap .npy of the scored samples)
//
// The labels use the grid of the graph's TemporalModelNode (the grid the heads predict on).
// Errors name what the graph lacks (a NuScenesSourceNode, a HeadsNode, a TemporalModelNode)
// or a node name that is already taken.
#pragma once

#include "core/status.h"
#include "proto/graph.pb.h"
#include "stages/labels/labels_options.pb.h"
#include "stages/metrics/metrics_options.pb.h"
#include "stages/postprocess/postprocess_options.pb.h"

namespace tbp::app {

struct EvaluationSettings {
  LabelsNodeOptions::Warp warp = LabelsNodeOptions::FIERY;
  double short_range_m = 30.0;
  double resolution = 0.5;  // set by AddEvaluationNodes: the grid's cell size
  PostprocessOptions::FutureInstances future_instances = PostprocessOptions::PER_FRAME;
};

Status AddEvaluationNodes(GraphConfig* config, EvaluationSettings* settings);

}  // namespace tbp::app
