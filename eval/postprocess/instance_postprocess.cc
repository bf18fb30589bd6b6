#include "eval/postprocess/instance_postprocess.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "eval/postprocess/flow_warp_instances.h"
#include "eval/postprocess/hungarian.h"

namespace tbp::eval {
namespace {

at::Tensor AsFloat(const at::Tensor& t) { return t.to(at::kFloat).contiguous(); }

bool IsFloating(const at::Tensor& t) { return t.defined() && at::isFloatingType(t.scalar_type()); }

// Sorted unique values -> 0..K (FIERY's make_instance_seg_consecutive). ids: int32 [X, Y].
void RelabelConsecutive(at::Tensor& ids) {
  int32_t* p = ids.data_ptr<int32_t>();
  const int64_t n = ids.numel();
  std::vector<int32_t> values(p, p + n);
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
  for (int64_t i = 0; i < n; ++i) {
    p[i] = static_cast<int32_t>(std::lower_bound(values.begin(), values.end(), p[i]) - values.begin());
  }
}

}  // namespace

std::vector<Centre> FindCentres(const at::Tensor& centerness, const PostprocessParams& params) {
  TORCH_CHECK(IsFloating(centerness), "FindCentres: centerness must be a floating tensor");
  TORCH_CHECK(centerness.dim() == 2 || (centerness.dim() == 3 && centerness.size(0) == 1),
              "FindCentres: centerness must be [X, Y] or [1, X, Y], got ", centerness.sizes());
  TORCH_CHECK(params.nms_kernel >= 1 && params.nms_kernel % 2 == 1, "FindCentres: nms_kernel must be odd, got ",
              params.nms_kernel);
  TORCH_CHECK(params.max_centres >= 0, "FindCentres: max_centres must be >= 0");
  const at::Tensor heat_in = AsFloat(centerness.dim() == 3 ? centerness[0] : centerness);
  const int64_t rows = heat_in.size(0), cols = heat_in.size(1);
  const float* src = heat_in.data_ptr<float>();

  // F.threshold(x, 0.1, -1): x > threshold stays, everything else (0.1f itself too) is -1.
  // The threshold is a float32 scalar, as torch casts it to the tensor's dtype.
  const float threshold = static_cast<float>(params.centre_threshold);
  std::vector<float> heat(rows * cols);
  for (int64_t i = 0; i < rows * cols; ++i) heat[i] = src[i] > threshold ? src[i] : -1.0f;

  // Max-pool, stride 1, padding (k-1)/2: padded cells never win (-inf), so the window is
  // simply clipped to the grid. A pixel equal to its window's maximum survives, so equal
  // neighbouring maxima (plateaus) all do.
  const int64_t r = (params.nms_kernel - 1) / 2;
  std::vector<Centre> centres;
  for (int64_t x = 0; x < rows; ++x) {
    for (int64_t y = 0; y < cols; ++y) {
      const float v = heat[x * cols + y];
      if (!(v > 0.0f)) continue;
      float pooled = -std::numeric_limits<float>::infinity();
      for (int64_t i = std::max<int64_t>(0, x - r); i <= std::min(rows - 1, x + r); ++i) {
        for (int64_t j = std::max<int64_t>(0, y - r); j <= std::min(cols - 1, y + r); ++j) {
          pooled = std::max(pooled, heat[i * cols + j]);
        }
      }
      if (v == pooled) centres.emplace_back(x, y);
    }
  }
  // Raster order already; FIERY truncates to the first max_centres, not the strongest.
  if (static_cast<int64_t>(centres.size()) > params.max_centres) centres.resize(params.max_centres);
  return centres;
}

at::Tensor ExtractInstances(const at::Tensor& segmentation, const at::Tensor& centerness, const at::Tensor& offset,
                            const PostprocessParams& params) {
  TORCH_CHECK(IsFloating(segmentation) && segmentation.dim() == 3 && segmentation.size(0) == 2,
              "ExtractInstances: segmentation must be floating [2, X, Y], got ", segmentation.sizes());
  const int64_t rows = segmentation.size(1), cols = segmentation.size(2);
  TORCH_CHECK(IsFloating(offset) && offset.sizes() == at::IntArrayRef({2, rows, cols}),
              "ExtractInstances: offset must be floating [2, ", rows, ", ", cols, "], got ", offset.sizes());
  TORCH_CHECK(
      centerness.defined() && centerness.dim() >= 2 && centerness.size(-2) == rows && centerness.size(-1) == cols,
      "ExtractInstances: centerness ", centerness.sizes(), " does not match the grid ", rows, " x ", cols);

  at::Tensor ids = at::zeros({rows, cols}, at::kInt);
  const std::vector<Centre> centres = FindCentres(centerness, params);
  if (centres.empty()) return ids;  // FIERY: no centre, the whole frame is background

  const at::Tensor seg = AsFloat(segmentation);
  const at::Tensor off = AsFloat(offset);
  const float* bg_score = seg.data_ptr<float>();
  const float* fg_score = bg_score + rows * cols;
  const float* off_row = off.data_ptr<float>();
  const float* off_col = off_row + rows * cols;
  int32_t* out = ids.data_ptr<int32_t>();
  std::vector<float> cr(centres.size()), cc(centres.size());
  for (size_t k = 0; k < centres.size(); ++k) {
    cr[k] = static_cast<float>(centres[k].first);
    cc[k] = static_cast<float>(centres[k].second);
  }
  for (int64_t x = 0; x < rows; ++x) {
    for (int64_t y = 0; y < cols; ++y) {
      const int64_t p = x * cols + y;
      // argmax over the two classes returns the first maximum: a tie is background.
      if (!(fg_score[p] > bg_score[p])) continue;
      // Where p votes, in float32 like FIERY's pixel grid + offset; the norm as torch.norm
      // computes it, so ties (to the lowest index, argmin's first) fall the same way.
      const float vr = static_cast<float>(x) + off_row[p];
      const float vc = static_cast<float>(y) + off_col[p];
      size_t best = 0;
      float best_d = std::numeric_limits<float>::infinity();
      for (size_t k = 0; k < centres.size(); ++k) {
        const float dr = cr[k] - vr, dc = cc[k] - vc;
        const float d = std::sqrt(dr * dr + dc * dc);
        if (d < best_d) {
          best_d = d;
          best = k;
        }
      }
      out[p] = static_cast<int32_t>(best + 1);
    }
  }
  RelabelConsecutive(ids);
  return ids;
}

namespace {

// One step of MakeTemporallyConsistent: frame t's consistent ids carried into frame t + 1.
struct FramePair {
  const int32_t* prev;      // cons[t], [X, Y]
  const int32_t* next_raw;  // raw[t+1]
  int32_t* next;            // cons[t+1], on entry a copy of raw[t+1]
  const float* flow_row;    // flow[t][0]
  const float* flow_col;    // flow[t][1]
  int64_t plane, cols;
};

// P: sorted unique ids of cons[t] without the first one (assumed to be background), and each
// id's index in that list.
struct TrackedIds {
  std::map<int32_t, size_t> index_of;
  std::vector<int32_t> ids;
};

TrackedIds TrackedIdsOf(const FramePair& f) {
  TrackedIds tracked;
  for (int64_t p = 0; p < f.plane; ++p) tracked.index_of.emplace(f.prev[p], 0);
  if (!tracked.index_of.empty()) tracked.index_of.erase(tracked.index_of.begin());
  for (auto& [id, index] : tracked.index_of) {
    index = tracked.ids.size();
    tracked.ids.push_back(id);
  }
  return tracked;
}

// Sums of rows, columns and pixel counts per instance (means un-rounded: sum / count).
struct PositionSums {
  std::vector<double> row, col, count;
  explicit PositionSums(size_t n) : row(n, 0.0), col(n, 0.0), count(n, 0.0) {}
};

// Where each tracked instance goes: the mean of pixel + flow_t over its pixels.
PositionSums WarpedPositions(const FramePair& f, const TrackedIds& tracked) {
  PositionSums w(tracked.ids.size());
  for (int64_t p = 0; p < f.plane; ++p) {
    auto it = tracked.index_of.find(f.prev[p]);
    if (it == tracked.index_of.end()) continue;
    w.row[it->second] += static_cast<double>(p / f.cols) + f.flow_row[p];
    w.col[it->second] += static_cast<double>(p % f.cols) + f.flow_col[p];
    w.count[it->second] += 1.0;
  }
  return w;
}

// The next frame's instances 1..k_max: their positions (indexed by id) and the ids that have
// pixels (all of them after ExtractInstances).
struct NextInstances {
  PositionSums positions;
  std::vector<int32_t> present;
};

NextInstances NextInstancesOf(const FramePair& f, int32_t k_max) {
  NextInstances next{PositionSums(k_max + 1), {}};
  PositionSums& m = next.positions;
  for (int64_t p = 0; p < f.plane; ++p) {
    const int32_t j = f.next_raw[p];
    if (j < 1) continue;
    m.row[j] += static_cast<double>(p / f.cols);
    m.col[j] += static_cast<double>(p % f.cols);
    m.count[j] += 1.0;
  }
  for (int32_t j = 1; j <= k_max; ++j) {
    if (m.count[j] > 0) next.present.push_back(j);
  }
  return next;
}

// Distances [tracked, present] between the warped and the next frame's mean positions.
std::vector<double> MatchCosts(const PositionSums& w, const PositionSums& m, const std::vector<int32_t>& present) {
  const size_t tracked = w.count.size();
  std::vector<double> cost(tracked * present.size());
  for (size_t i = 0; i < tracked; ++i) {
    const double ir = w.row[i] / w.count[i], ic = w.col[i] / w.count[i];
    for (size_t c = 0; c < present.size(); ++c) {
      const int32_t j = present[c];
      cost[i * present.size() + c] = std::hypot(m.row[j] / m.count[j] - ir, m.col[j] / m.count[j] - ic);
    }
  }
  return cost;
}

// Matched (and close enough) ids take the tracked id; the rest, ascending, new ids
// (FIERY walks a Python set, ascending for small ids; only which fresh id goes to which
// new instance could differ, and fresh ids are unseen, so the metrics cannot tell).
void RelabelNextFrame(const FramePair& f, const TrackedIds& tracked, const std::vector<int32_t>& present,
                      const std::vector<double>& cost, int32_t k_max, float threshold, int64_t& largest) {
  const auto pairs = MinCostAssignment(cost, static_cast<int>(tracked.ids.size()), static_cast<int>(present.size()));
  std::vector<int32_t> new_id(k_max + 1, 0);
  std::vector<char> matched(k_max + 1, 0);
  for (const auto& [i, c] : pairs) {
    if (static_cast<float>(cost[i * present.size() + c]) < threshold) {
      new_id[present[c]] = tracked.ids[i];
      matched[present[c]] = 1;
    }
  }
  for (int32_t j : present) {
    if (!matched[j]) new_id[j] = static_cast<int32_t>(++largest);
  }
  for (int64_t p = 0; p < f.plane; ++p) {
    if (f.next_raw[p] >= 1) f.next[p] = new_id[f.next_raw[p]];
  }
}

// Frame t + 1's ids from frame t's; `largest` is the largest id handed out so far.
void CarryIdsForward(const FramePair& f, float threshold, int64_t& largest) {
  const TrackedIds tracked = TrackedIdsOf(f);
  // Quirk: nothing to track, so raw[t+1] stays verbatim and `largest` does not move.
  if (tracked.ids.empty()) return;
  const PositionSums warped = WarpedPositions(f, tracked);
  const int32_t k_max = *std::max_element(f.next_raw, f.next_raw + f.plane);
  if (k_max <= 0) return;  // quirk: nothing to match, raw[t+1] stays verbatim
  const NextInstances next = NextInstancesOf(f, k_max);
  const std::vector<double> cost = MatchCosts(warped, next.positions, next.present);
  RelabelNextFrame(f, tracked, next.present, cost, k_max, threshold, largest);
}

}  // namespace

at::Tensor MakeTemporallyConsistent(const at::Tensor& raw, const at::Tensor& flow, double match_threshold_px) {
  TORCH_CHECK(raw.defined() && raw.dim() == 3 && !at::isFloatingType(raw.scalar_type()),
              "MakeTemporallyConsistent: raw must be an integer [T, X, Y] tensor, got ", raw.sizes());
  const int64_t steps = raw.size(0), rows = raw.size(1), cols = raw.size(2);
  TORCH_CHECK(IsFloating(flow) && flow.sizes() == at::IntArrayRef({steps, 2, rows, cols}),
              "MakeTemporallyConsistent: flow must be floating [", steps, ", 2, ", rows, ", ", cols, "], got ",
              flow.sizes());
  const at::Tensor raw_ids = raw.to(at::kInt).contiguous();
  const at::Tensor fl = AsFloat(flow);
  at::Tensor cons = raw_ids.clone();
  if (steps == 0) return cons;
  const int64_t plane = rows * cols;
  const int32_t* raw_p = raw_ids.data_ptr<int32_t>();
  const float* flow_p = fl.data_ptr<float>();
  int32_t* cons_p = cons.data_ptr<int32_t>();
  // The strict threshold compares float32 distances, as FIERY's numpy array holds them.
  const float threshold = static_cast<float>(match_threshold_px);

  // cons[0] = raw[0]; largest = max(raw[0]).
  int64_t largest = *std::max_element(raw_p, raw_p + plane);
  for (int64_t t = 0; t + 1 < steps; ++t) {
    FramePair f;
    f.prev = cons_p + t * plane;
    f.next_raw = raw_p + (t + 1) * plane;
    f.next = cons_p + (t + 1) * plane;
    f.flow_row = flow_p + t * 2 * plane;
    f.flow_col = f.flow_row + plane;
    f.plane = plane;
    f.cols = cols;
    CarryIdsForward(f, threshold, largest);
  }
  return cons;
}

at::Tensor SegmentationArgmax(const at::Tensor& segmentation) {
  TORCH_CHECK(
      IsFloating(segmentation) && segmentation.dim() == 4 && segmentation.size(1) >= 1 && segmentation.size(1) <= 256,
      "SegmentationArgmax: segmentation must be floating [T, C, X, Y], got ", segmentation.sizes());
  const at::Tensor seg = AsFloat(segmentation);
  const int64_t steps = seg.size(0), classes = seg.size(1), plane = seg.size(2) * seg.size(3);
  at::Tensor out = at::zeros({steps, seg.size(2), seg.size(3)}, at::kByte);
  const float* s = seg.data_ptr<float>();
  uint8_t* o = out.data_ptr<uint8_t>();
  for (int64_t t = 0; t < steps; ++t) {
    const float* frame = s + t * classes * plane;
    for (int64_t p = 0; p < plane; ++p) {
      int64_t best = 0;
      for (int64_t c = 1; c < classes; ++c) {
        if (frame[c * plane + p] > frame[best * plane + p]) best = c;  // strict: first maximum wins
      }
      o[t * plane + p] = static_cast<uint8_t>(best);
    }
  }
  return out;
}

PostprocessResult Postprocess(const at::Tensor& segmentation, const at::Tensor& centerness, const at::Tensor& offset,
                              const at::Tensor& flow, const PostprocessParams& params) {
  TORCH_CHECK(segmentation.defined() && segmentation.dim() == 4 && segmentation.size(1) == 2,
              "Postprocess: segmentation must be [T, 2, X, Y], got ", segmentation.sizes());
  const int64_t steps = segmentation.size(0), rows = segmentation.size(2), cols = segmentation.size(3);
  TORCH_CHECK(centerness.defined() && centerness.sizes() == at::IntArrayRef({steps, 1, rows, cols}),
              "Postprocess: centerness must be [", steps, ", 1, ", rows, ", ", cols, "], got ", centerness.sizes());
  TORCH_CHECK(offset.defined() && offset.sizes() == at::IntArrayRef({steps, 2, rows, cols}),
              "Postprocess: offset must be [", steps, ", 2, ", rows, ", ", cols, "], got ", offset.sizes());
  TORCH_CHECK(flow.defined() && flow.sizes() == at::IntArrayRef({steps, 2, rows, cols}), "Postprocess: flow must be [",
              steps, ", 2, ", rows, ", ", cols, "], got ", flow.sizes());
  if (params.future == PostprocessParams::FutureInstances::kFlowWarp) {
    TORCH_CHECK(steps >= 1, "Postprocess: flow-warped future instances need the present frame, got 0 frames");
    // Only the instances move: the segmentation (IoU's input) stays the head's, as PowerBEV
    // scores it, so the choice of instance decoding changes VPQ alone.
    at::Tensor instance =
        WarpInstancesByFlow(ExtractInstances(segmentation[0], centerness[0], offset[0], params), flow);
    return {instance, SegmentationArgmax(segmentation)};
  }
  at::Tensor raw = at::zeros({steps, rows, cols}, at::kInt);
  for (int64_t t = 0; t < steps; ++t) {
    raw[t].copy_(ExtractInstances(segmentation[t], centerness[t], offset[t], params));
  }
  return {MakeTemporallyConsistent(raw, flow, params.match_threshold_px), SegmentationArgmax(segmentation)};
}

}  // namespace tbp::eval
