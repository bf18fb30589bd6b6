// FIERY's BEV metrics (docs/evaluation.md): vehicle IoU and video panoptic quality
// (VPQ = VRQ * VSQ), at long range (the whole grid) and short range (the central
// 30 m x 30 m crop), kept as counts so that shards of a dataset can be scored apart and
// summed (MetricCounts::Add) before Finalize turns counts into values.
//
// Inputs per sample are already post-processed maps: instance ids int32 [T, X, Y]
// (0 = background, ids temporally consistent) and class maps [T, X, Y] (1 = vehicle),
// for prediction and ground truth alike. Both ranges crop these maps, so post-processing
// has happened on the full grid first (docs/evaluation.md).
//
// Protocol details reproduced on purpose (VPQ): a pair matches only if IoU > 0.5
// strictly (tested as 2 * inter > union in integers); a GT id matched to a different
// prediction id than before in the same sample is an identity switch (FN + 1, FP + 1,
// no TP); the GT -> pred mapping lives for one sample across its frames, reset between
// samples; values are pooled ratios over all frames and samples, with den clamped to 1.
//
// Torch-free: maps come in as MapStack views of plain memory, so that sanitizer and fuzz
// builds of the metrics need no LibTorch; eval/metrics/tensor_metrics.h takes tensors.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace tbp::eval {

// The additive counts of one range, for the whole set or for one frame index t.
struct Counts {
  // Semantic IoU of the vehicle class: pixels of all frames.
  int64_t iou_tp = 0, iou_fp = 0, iou_fn = 0;
  // Video panoptic quality of the vehicle class.
  int64_t pq_tp = 0, pq_fp = 0, pq_fn = 0;
  double pq_iou_sum = 0;

  void Add(const Counts& other);
  bool operator==(const Counts& other) const;
};

// Binary IoU counts of one hd-map layer (not part of FIERY's protocol; TBP-Former reports
// drivable area and lane IoU).
struct SemanticCounts {
  int64_t tp = 0, fp = 0, fn = 0;
  void Add(const SemanticCounts& other);
  bool operator==(const SemanticCounts& other) const;
};

struct RangeCounts : Counts {
  // per_frame[t]: the counts of frame t alone; summed over t they give the totals above.
  std::vector<Counts> per_frame;
  // hd-map layers, [0] drivable area, [1] lane; counted only where both sides have one.
  std::array<SemanticCounts, 2> hdmap;

  void Add(const RangeCounts& other);
  bool operator==(const RangeCounts& other) const;
};

struct MetricCounts {
  RangeCounts short_range, long_range;
  int64_t num_samples = 0;    // samples whose instance/segmentation maps were scored
  int64_t hdmap_samples = 0;  // samples whose hd maps were scored

  void Add(const MetricCounts& other);
  bool operator==(const MetricCounts& other) const;
};

struct MetricOptions {
  double resolution = 0.5;      // metres per cell of the maps
  double short_range_m = 30.0;  // side of the central square of the short range
};

// A window of rows and columns of the grid.
struct CropWindow {
  int64_t row0 = 0, rows = 0, col0 = 0, cols = 0;
};

// The short-range crop of an X x Y grid: round(short_range_m / resolution) cells per axis
// (at most the grid), starting at (X - cells) / 2. 200 x 200 @ 0.5 m: rows/cols 70..129.
CropWindow ShortRangeCrop(int64_t rows, int64_t cols, const MetricOptions& options);

// A [depth, rows, cols] stack of maps in memory someone else owns: the element at (t, r, c)
// is data[t * plane_stride + r * row_stride + c]. A crop is a view of the same memory.
template <typename T>
struct MapStack {
  const T* data = nullptr;
  int64_t depth = 0, rows = 0, cols = 0;
  int64_t plane_stride = 0, row_stride = 0;

  // A dense C-order [depth, rows, cols] array.
  static MapStack Dense(const T* data, int64_t depth, int64_t rows, int64_t cols) {
    return {data, depth, rows, cols, rows * cols, cols};
  }
  T at(int64_t t, int64_t r, int64_t c) const { return data[t * plane_stride + r * row_stride + c]; }
  MapStack Crop(const CropWindow& w) const {
    return {data + w.row0 * row_stride + w.col0, depth, w.rows, w.cols, plane_stride, row_stride};
  }
  bool SameShape(const MapStack& o) const { return depth == o.depth && rows == o.rows && cols == o.cols; }
};

// Instance ids (0 = background) or classes (1 = vehicle), [T, X, Y].
using IdMaps = MapStack<int32_t>;
// Cells that are on (nonzero), [C, X, Y].
using BinaryMaps = MapStack<uint8_t>;

// Counts of one sample, both ranges, num_samples = 1. IoU compares the class maps
// (vehicle = 1), VPQ the instance maps. InvalidArgument, naming the map, when the four
// maps differ in shape.
StatusOr<MetricCounts> ScoreSample(const IdMaps& pred_instance, const IdMaps& pred_segmentation,
                                   const IdMaps& gt_instance, const IdMaps& gt_segmentation,
                                   const MetricOptions& options);

// HD-map counts of one sample (hdmap_samples = 1, num_samples = 0) from [2, X, Y] on/off
// maps (drivable, lane). InvalidArgument when the shapes differ or there are not 2 layers.
StatusOr<MetricCounts> ScoreHdMap(const BinaryMaps& pred_hdmap, const BinaryMaps& gt_hdmap,
                                  const MetricOptions& options);

struct MetricValues {
  double iou_short = 0, iou_long = 0;
  double vpq_short = 0, vpq_long = 0;
  double vrq_short = 0, vrq_long = 0;
  double vsq_short = 0, vsq_long = 0;
  int64_t num_samples = 0;
  // hd-map IoU, meaningful when hdmap_samples > 0.
  double drivable_short = 0, drivable_long = 0, lane_short = 0, lane_long = 0;
  int64_t hdmap_samples = 0;
};

// The value formulas: IoU = TP / (TP + FP + FN) (0 when nothing is present),
// den = max(TP + FP/2 + FN/2, 1), VPQ = IoU_sum / den, VRQ = TP / den,
// VSQ = IoU_sum / max(TP, 1). All in [0, 1].
double IoUOf(int64_t tp, int64_t fp, int64_t fn);
double VpqOf(const Counts& c);
double VrqOf(const Counts& c);
double VsqOf(const Counts& c);
MetricValues Finalize(const MetricCounts& counts);

// {"iou": {"short", "long"}, "vpq": {...}, "vrq": {...}, "vsq": {...}, "num_samples",
//  "per_frame": {"iou": {"short": [..], "long": [..]}, "vpq": ..., "vrq": ..., "vsq": ...},
//  "hdmap_iou": {"drivable": {...}, "lane": {...}, "num_samples"} (when scored),
//  "counts": the raw counts, which CountsFromJson reads back}.
std::string MetricsJson(const MetricCounts& counts);

// Reads the "counts" of a MetricsJson document (or a bare counts object).
StatusOr<MetricCounts> CountsFromJson(const std::string& json);

// A Markdown table in the paper's layout (Table 1: IoU and VPQ, short and long), with VRQ
// and VSQ beside them, values x100 to one decimal; a second table for the hd map when
// it was scored.
std::string MetricsMarkdown(const MetricValues& values, const std::string& method = "tbp");

}  // namespace tbp::eval
