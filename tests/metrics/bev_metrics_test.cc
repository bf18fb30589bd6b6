// The metric test cases of docs/evaluation.md (TC1..TC11) with their expected values,
// plus properties: shards sum to the union, a perfect prediction scores 1, an identity
// switch costs what VPQ's rule says (docs/evaluation.md), and random maps agree with a naive pixel-loop reference.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <map>
#include <random>
#include <set>

#include "eval/metrics/tensor_metrics.h"

namespace tbp::eval {
namespace {

at::Tensor Map(int64_t frames, int64_t rows, int64_t cols) { return at::zeros({frames, rows, cols}, at::kInt); }

// Paints id over rows r0..r1, cols c0..c1 (inclusive) of frame t.
void Box(at::Tensor& m, int64_t t, int64_t r0, int64_t r1, int64_t c0, int64_t c1, int32_t id) {
  m[t].slice(0, r0, r1 + 1).slice(1, c0, c1 + 1).fill_(id);
}

at::Tensor SegOf(const at::Tensor& inst) { return (inst > 0).to(at::kByte); }

// The protocol's convention: the IoU metric is fed the `inst > 0` maps.
MetricCounts Score(const at::Tensor& pred, const at::Tensor& gt, double resolution = 0.5) {
  MetricOptions options;
  options.resolution = resolution;
  return ScoreSample(pred, SegOf(pred), gt, SegOf(gt), options);
}

void ExpectPq(const Counts& c, int64_t tp, int64_t fp, int64_t fn, double iou_sum) {
  EXPECT_EQ(c.pq_tp, tp);
  EXPECT_EQ(c.pq_fp, fp);
  EXPECT_EQ(c.pq_fn, fn);
  EXPECT_NEAR(c.pq_iou_sum, iou_sum, 1e-12);
}

// Small grids are smaller than the 30 m crop, so both ranges are the whole grid.
void ExpectRangesEqual(const MetricCounts& c) { EXPECT_TRUE(c.short_range == c.long_range); }

TEST(BevMetricsTest, ShortRangeCrop) {
  const CropWindow paper = ShortRangeCrop(200, 200, MetricOptions{0.5, 30.0});
  EXPECT_EQ(paper.row0, 70);
  EXPECT_EQ(paper.rows, 60);  // rows 70..129
  EXPECT_EQ(paper.col0, 70);
  EXPECT_EQ(paper.cols, 60);
  const CropWindow tiny = ShortRangeCrop(50, 50, MetricOptions{1.0, 30.0});
  EXPECT_EQ(tiny.row0, 10);
  EXPECT_EQ(tiny.rows, 30);
  const CropWindow small = ShortRangeCrop(4, 6, MetricOptions{0.5, 30.0});  // clamped to the grid
  EXPECT_EQ(small.row0, 0);
  EXPECT_EQ(small.rows, 4);
  EXPECT_EQ(small.col0, 0);
  EXPECT_EQ(small.cols, 6);
}

TEST(BevMetricsTest, TC1PerfectMatchWithDifferentIds) {
  at::Tensor gt = Map(1, 4, 4), pred = Map(1, 4, 4);
  Box(gt, 0, 1, 2, 1, 2, 1);
  Box(pred, 0, 1, 2, 1, 2, 7);
  const MetricCounts c = Score(pred, gt);
  ExpectPq(c.long_range, 1, 0, 0, 1.0);
  const MetricValues v = Finalize(c);
  EXPECT_DOUBLE_EQ(v.vpq_long, 1.0);
  EXPECT_DOUBLE_EQ(v.vsq_long, 1.0);
  EXPECT_DOUBLE_EQ(v.vrq_long, 1.0);
  EXPECT_DOUBLE_EQ(v.iou_long, 1.0);
  ExpectRangesEqual(c);
}

TEST(BevMetricsTest, TC2MissingPixel) {
  at::Tensor gt = Map(1, 4, 4), pred = Map(1, 4, 4);
  Box(gt, 0, 1, 2, 1, 2, 1);
  Box(pred, 0, 1, 2, 1, 2, 1);
  pred[0][2][2] = 0;
  const MetricCounts c = Score(pred, gt);
  ExpectPq(c.long_range, 1, 0, 0, 0.75);
  const MetricValues v = Finalize(c);
  EXPECT_DOUBLE_EQ(v.vpq_long, 0.75);
  EXPECT_DOUBLE_EQ(v.vsq_long, 0.75);
  EXPECT_DOUBLE_EQ(v.vrq_long, 1.0);
  EXPECT_DOUBLE_EQ(v.iou_long, 0.75);
  // Background (not reported): TP 12 of 13 pixels in either map.
  const int64_t bg_tp = 16 - c.long_range.iou_tp - c.long_range.iou_fp - c.long_range.iou_fn;
  EXPECT_NEAR(IoUOf(bg_tp, c.long_range.iou_fn, c.long_range.iou_fp), 12.0 / 13.0, 1e-12);
}

TEST(BevMetricsTest, TC3IoUExactlyHalfIsNotAMatch) {
  at::Tensor gt = Map(1, 3, 3), pred = Map(1, 3, 3);
  Box(gt, 0, 1, 1, 0, 1, 1);
  Box(pred, 0, 1, 1, 0, 0, 1);
  const MetricCounts c = Score(pred, gt);
  ExpectPq(c.long_range, 0, 1, 1, 0.0);
  const MetricValues v = Finalize(c);
  EXPECT_DOUBLE_EQ(v.vpq_long, 0.0);
  EXPECT_DOUBLE_EQ(v.vsq_long, 0.0);
  EXPECT_DOUBLE_EQ(v.vrq_long, 0.0);
  EXPECT_DOUBLE_EQ(v.iou_long, 0.5);
}

TEST(BevMetricsTest, TC4FalsePositiveOnEmptyGroundTruth) {
  at::Tensor gt = Map(1, 4, 4), pred = Map(1, 4, 4);
  Box(pred, 0, 0, 0, 0, 2, 1);
  const MetricCounts c = Score(pred, gt);
  ExpectPq(c.long_range, 0, 1, 0, 0.0);
  EXPECT_EQ(c.long_range.iou_tp, 0);
  EXPECT_EQ(c.long_range.iou_fp, 3);
  const MetricValues v = Finalize(c);
  EXPECT_DOUBLE_EQ(v.vpq_long, 0.0);  // den = max(0.5, 1) = 1
  EXPECT_DOUBLE_EQ(v.iou_long, 0.0);
}

TEST(BevMetricsTest, TC5OneMatchOneMissOneFalsePositive) {
  at::Tensor gt = Map(1, 6, 8), pred = Map(1, 6, 8);
  Box(gt, 0, 0, 0, 0, 4, 1);
  Box(gt, 0, 4, 4, 5, 7, 2);
  Box(pred, 0, 0, 0, 0, 3, 3);
  Box(pred, 0, 2, 2, 6, 7, 4);
  const MetricCounts c = Score(pred, gt);
  ExpectPq(c.long_range, 1, 1, 1, 0.8);
  const MetricValues v = Finalize(c);
  EXPECT_NEAR(v.vpq_long, 0.4, 1e-12);
  EXPECT_NEAR(v.vsq_long, 0.8, 1e-12);
  EXPECT_NEAR(v.vrq_long, 0.5, 1e-12);
  EXPECT_NEAR(v.iou_long, 0.4, 1e-12);
}

// GT id 5 at rows 1..2, cols 1..2 in every frame; pred the same pixels with `ids` per frame.
MetricCounts SwitchCase(const std::vector<int32_t>& ids) {
  const auto frames = static_cast<int64_t>(ids.size());
  at::Tensor gt = Map(frames, 4, 4), pred = Map(frames, 4, 4);
  for (int64_t t = 0; t < frames; ++t) {
    Box(gt, t, 1, 2, 1, 2, 5);
    if (ids[t] > 0) Box(pred, t, 1, 2, 1, 2, ids[t]);
  }
  return Score(pred, gt);
}

TEST(BevMetricsTest, TC6IdentitySwitch) {
  const MetricCounts c = SwitchCase({1, 1, 2});
  ExpectPq(c.long_range, 2, 1, 1, 2.0);
  const MetricValues v = Finalize(c);
  EXPECT_NEAR(v.vpq_long, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(v.vrq_long, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(v.vsq_long, 1.0, 1e-12);
  ExpectRangesEqual(c);
  // Per frame: the switch is at t = 2.
  ASSERT_EQ(c.long_range.per_frame.size(), 3u);
  ExpectPq(c.long_range.per_frame[0], 1, 0, 0, 1.0);
  ExpectPq(c.long_range.per_frame[1], 1, 0, 0, 1.0);
  ExpectPq(c.long_range.per_frame[2], 0, 1, 1, 0.0);
}

TEST(BevMetricsTest, TC6bNewIdKeptAfterTheSwitch) {
  const MetricCounts c = SwitchCase({1, 1, 2, 2});
  ExpectPq(c.long_range, 3, 1, 1, 3.0);
  EXPECT_NEAR(Finalize(c).vpq_long, 0.75, 1e-12);
}

TEST(BevMetricsTest, TC7TwoSwitches) {
  const MetricCounts c = SwitchCase({1, 2, 1});
  ExpectPq(c.long_range, 1, 2, 2, 1.0);
  const MetricValues v = Finalize(c);
  EXPECT_NEAR(v.vpq_long, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(v.vrq_long, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(v.vsq_long, 1.0, 1e-12);
}

TEST(BevMetricsTest, TC8MappingIsResetPerSample) {
  MetricCounts total;
  total.Add(SwitchCase({1}));
  total.Add(SwitchCase({5}));
  EXPECT_EQ(total.num_samples, 2);
  ExpectPq(total.long_range, 2, 0, 0, 2.0);
  EXPECT_DOUBLE_EQ(Finalize(total).vpq_long, 1.0);
}

TEST(BevMetricsTest, TC9MappingPersistsOverAnUnmatchedFrame) {
  const MetricCounts c = SwitchCase({1, 0, 3});
  ExpectPq(c.long_range, 1, 1, 2, 1.0);
  const MetricValues v = Finalize(c);
  EXPECT_NEAR(v.vpq_long, 0.4, 1e-12);
  EXPECT_NEAR(v.vrq_long, 0.4, 1e-12);
  EXPECT_NEAR(v.vsq_long, 1.0, 1e-12);
}

TEST(BevMetricsTest, TC10CropChangesTheMatch) {
  at::Tensor gt = Map(1, 200, 200), pred = Map(1, 200, 200);
  Box(gt, 0, 64, 71, 100, 101, 1);
  Box(pred, 0, 66, 73, 100, 101, 1);
  const MetricCounts c = Score(pred, gt, 0.5);
  const MetricValues v = Finalize(c);
  // 100 x 100 m: inter 12, union 20.
  ExpectPq(c.long_range, 1, 0, 0, 0.6);
  EXPECT_NEAR(v.vpq_long, 0.6, 1e-12);
  EXPECT_NEAR(v.vsq_long, 0.6, 1e-12);
  EXPECT_NEAR(v.vrq_long, 1.0, 1e-12);
  EXPECT_NEAR(v.iou_long, 0.6, 1e-12);
  // 30 x 30 m (rows 70..129): GT 4 px, pred 8 px, inter 4, union 8: IoU 0.5, not matched.
  ExpectPq(c.short_range, 0, 1, 1, 0.0);
  EXPECT_NEAR(v.vpq_short, 0.0, 1e-12);
  EXPECT_NEAR(v.iou_short, 0.5, 1e-12);
}

TEST(BevMetricsTest, TC11IoUIsPooledNotAveraged) {
  auto row = [](std::vector<int32_t> v) { return at::tensor(v, at::kInt).reshape({1, 1, 4}); };
  MetricCounts total;
  total.Add(Score(row({1, 0, 0, 0}), row({1, 0, 0, 0})));
  total.Add(Score(row({1, 1, 1, 1}), row({1, 0, 0, 0})));
  EXPECT_EQ(total.long_range.iou_tp, 2);
  EXPECT_EQ(total.long_range.iou_fp, 3);
  EXPECT_EQ(total.long_range.iou_fn, 0);
  EXPECT_NEAR(Finalize(total).iou_long, 0.4, 1e-12);
  // Background, pooled: TP 3 (of sample 1), FP 0, FN 3 (sample 2) -> 0.5.
  EXPECT_NEAR(IoUOf(3, total.long_range.iou_fn, total.long_range.iou_fp), 0.5, 1e-12);
}

TEST(BevMetricsTest, SegmentationMapDrivesIoUAndInstanceMapDrivesVpq) {
  // IoU reads the class maps, VPQ the instance maps: here they disagree on purpose.
  at::Tensor gt = Map(1, 4, 4), pred = Map(1, 4, 4);
  Box(gt, 0, 0, 1, 0, 1, 3);
  Box(pred, 0, 0, 1, 0, 1, 9);
  at::Tensor pred_seg = at::zeros({1, 4, 4}, at::kByte);  // pred claims no vehicle pixel
  const MetricCounts c = ScoreSample(pred, pred_seg, gt, SegOf(gt), MetricOptions{});
  EXPECT_EQ(c.long_range.iou_tp, 0);
  EXPECT_EQ(c.long_range.iou_fn, 4);
  ExpectPq(c.long_range, 1, 0, 0, 1.0);
}

TEST(BevMetricsTest, ValidateSampleNamesTheMap) {
  const at::Tensor gt = Map(2, 8, 8);
  const Status bad = ValidateSample(Map(2, 8, 9), SegOf(gt), gt, SegOf(gt));
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("pred instance"), std::string::npos) << bad.message();
  const Status float_seg = ValidateSample(gt, at::zeros({2, 8, 8}), gt, SegOf(gt));
  EXPECT_NE(float_seg.message().find("pred segmentation"), std::string::npos) << float_seg.message();
  EXPECT_TRUE(ValidateSample(gt, SegOf(gt), gt, SegOf(gt)).ok());
  EXPECT_THROW(Score(Map(2, 8, 9), gt), c10::Error);
}

// --- random maps ----------------------------------------------------------------------

constexpr int64_t kFrames = 3, kSize = 40;  // at 1 m: short range = rows/cols 5..34
constexpr double kRes = 1.0;

struct Sample {
  at::Tensor pred, gt;
};

// Drifting boxes with random ids; the prediction jitters each box, sometimes drops it,
// sometimes switches its id, and adds false positives. The last box sits in the centre.
Sample RandomSample(std::mt19937* rng, bool perfect = false) {
  std::uniform_int_distribution<int> pos(0, kSize - 1), size(2, 8), jitter(-1, 1), coin(0, 9);
  at::Tensor gt = Map(kFrames, kSize, kSize), pred = Map(kFrames, kSize, kSize);
  struct Obj {
    int r, c, h, w, dr, dc;
    int32_t id, pred_id;
  };
  std::vector<Obj> objs;
  for (int k = 0; k < 6; ++k) {
    objs.push_back({pos(*rng), pos(*rng), size(*rng), size(*rng), jitter(*rng), jitter(*rng), 10 + 3 * k, 100 + k});
  }
  objs.push_back({17, 17, 5, 5, 0, 1, 7, 200});
  auto clip = [](int v) { return std::clamp(v, 0, static_cast<int>(kSize) - 1); };
  for (int64_t t = 0; t < kFrames; ++t) {
    for (Obj& o : objs) {
      const int r = o.r + o.dr * static_cast<int>(t), c = o.c + o.dc * static_cast<int>(t);
      Box(gt, t, clip(r), clip(r + o.h - 1), clip(c), clip(c + o.w - 1), o.id);
      if (perfect) continue;
      const int roll = coin(*rng);
      if (roll == 0) continue;           // missed
      if (roll == 1) o.pred_id += 1000;  // identity switch from here on
      const int pr = r + jitter(*rng), pc = c + jitter(*rng);
      Box(pred, t, clip(pr), clip(pr + o.h - 1 + jitter(*rng)), clip(pc), clip(pc + o.w - 1 + jitter(*rng)), o.pred_id);
    }
    if (!perfect && coin(*rng) < 5) {  // a false positive
      const int fr = pos(*rng) % 30;
      Box(pred, t, fr, fr + 2, 3, 5, 900 + static_cast<int32_t>(t));
    }
  }
  if (perfect) pred = gt.clone();
  return {pred, gt};
}

// IoU and VPQ written as plain loops over the window [lo, hi) of rows and columns,
// pairs tested by their float IoU against 0.5.
RangeCounts NaiveRange(const at::Tensor& pred_t, const at::Tensor& gt_t, int64_t lo, int64_t hi) {
  auto pred = pred_t.accessor<int32_t, 3>();
  auto gt = gt_t.accessor<int32_t, 3>();
  RangeCounts r;
  std::map<int32_t, int32_t> mapping;
  for (int64_t t = 0; t < pred_t.size(0); ++t) {
    Counts f;
    std::set<int32_t> gids, pids;
    for (int64_t i = lo; i < hi; ++i) {
      for (int64_t j = lo; j < hi; ++j) {
        const bool p = pred[t][i][j] > 0, g = gt[t][i][j] > 0;
        f.iou_tp += p && g;
        f.iou_fp += p && !g;
        f.iou_fn += !p && g;
        if (g) gids.insert(gt[t][i][j]);
        if (p) pids.insert(pred[t][i][j]);
      }
    }
    std::set<int32_t> gmatched, pmatched;
    for (int32_t g : gids) {
      for (int32_t p : pids) {
        int64_t inter = 0, uni = 0;
        for (int64_t i = lo; i < hi; ++i) {
          for (int64_t j = lo; j < hi; ++j) {
            const bool in_g = gt[t][i][j] == g, in_p = pred[t][i][j] == p;
            inter += in_g && in_p;
            uni += in_g || in_p;
          }
        }
        const double iou = static_cast<double>(inter) / static_cast<double>(uni);
        if (!(iou > 0.5)) continue;
        gmatched.insert(g);
        pmatched.insert(p);
        if (mapping.count(g) && mapping[g] != p) {
          ++f.pq_fn;
          ++f.pq_fp;
        } else {
          ++f.pq_tp;
          f.pq_iou_sum += iou;
        }
        mapping[g] = p;
      }
    }
    f.pq_fn += static_cast<int64_t>(gids.size() - gmatched.size());
    f.pq_fp += static_cast<int64_t>(pids.size() - pmatched.size());
    r.per_frame.push_back(f);
    r.Counts::Add(f);
  }
  return r;
}

void ExpectCountsNear(const Counts& a, const Counts& b) {
  EXPECT_EQ(a.iou_tp, b.iou_tp);
  EXPECT_EQ(a.iou_fp, b.iou_fp);
  EXPECT_EQ(a.iou_fn, b.iou_fn);
  EXPECT_EQ(a.pq_tp, b.pq_tp);
  EXPECT_EQ(a.pq_fp, b.pq_fp);
  EXPECT_EQ(a.pq_fn, b.pq_fn);
  EXPECT_NEAR(a.pq_iou_sum, b.pq_iou_sum, 1e-9);
}

TEST(BevMetricsTest, RandomMapsMatchNaiveReference) {
  std::mt19937 rng(7);
  int64_t with_fp = 0;
  for (int k = 0; k < 6; ++k) {
    const Sample s = RandomSample(&rng);
    const MetricCounts c = Score(s.pred, s.gt, kRes);
    const RangeCounts naive_long = NaiveRange(s.pred, s.gt, 0, kSize);
    const RangeCounts naive_short = NaiveRange(s.pred, s.gt, 5, 35);
    ExpectCountsNear(c.long_range, naive_long);
    ExpectCountsNear(c.short_range, naive_short);
    ASSERT_EQ(c.long_range.per_frame.size(), static_cast<size_t>(kFrames));
    for (int64_t t = 0; t < kFrames; ++t) {
      ExpectCountsNear(c.long_range.per_frame[t], naive_long.per_frame[t]);
      ExpectCountsNear(c.short_range.per_frame[t], naive_short.per_frame[t]);
    }
    with_fp += c.long_range.pq_fp > 0;
  }
  EXPECT_GT(with_fp, 0);  // the samples do exercise false positives
}

void ExpectValuesNear(const MetricValues& a, const MetricValues& b) {
  EXPECT_NEAR(a.iou_short, b.iou_short, 1e-12);
  EXPECT_NEAR(a.iou_long, b.iou_long, 1e-12);
  EXPECT_NEAR(a.vpq_short, b.vpq_short, 1e-12);
  EXPECT_NEAR(a.vpq_long, b.vpq_long, 1e-12);
  EXPECT_NEAR(a.vrq_short, b.vrq_short, 1e-12);
  EXPECT_NEAR(a.vrq_long, b.vrq_long, 1e-12);
  EXPECT_NEAR(a.vsq_short, b.vsq_short, 1e-12);
  EXPECT_NEAR(a.vsq_long, b.vsq_long, 1e-12);
  EXPECT_EQ(a.num_samples, b.num_samples);
}

TEST(BevMetricsTest, ShardsSumToTheUnion) {
  std::mt19937 rng(11);
  std::vector<MetricCounts> samples;
  for (int k = 0; k < 3; ++k) {
    const Sample s = RandomSample(&rng);
    samples.push_back(Score(s.pred, s.gt, kRes));
  }
  MetricCounts shard_a = samples[0], shard_b = samples[1];
  shard_b.Add(samples[2]);
  // Shards travel as metrics.json and are summed from their counts.
  auto a = CountsFromJson(MetricsJson(shard_a));
  auto b = CountsFromJson(MetricsJson(shard_b));
  ASSERT_TRUE(a.ok() && b.ok());
  MetricCounts summed = *a;
  summed.Add(*b);

  // The union as one pass over the three samples, counted against the naive reference.
  MetricCounts all;
  RangeCounts naive_long, naive_short;
  rng.seed(11);
  for (int k = 0; k < 3; ++k) {
    const Sample s = RandomSample(&rng);
    all.Add(Score(s.pred, s.gt, kRes));
    naive_long.Add(NaiveRange(s.pred, s.gt, 0, kSize));
    naive_short.Add(NaiveRange(s.pred, s.gt, 5, 35));
  }
  EXPECT_EQ(summed.num_samples, 3);
  ExpectCountsNear(summed.long_range, all.long_range);
  ExpectCountsNear(summed.short_range, all.short_range);
  ExpectCountsNear(summed.long_range, naive_long);
  ExpectCountsNear(summed.short_range, naive_short);
  for (int64_t t = 0; t < kFrames; ++t) ExpectCountsNear(summed.long_range.per_frame[t], all.long_range.per_frame[t]);
  ExpectValuesNear(Finalize(summed), Finalize(all));
}

TEST(BevMetricsTest, PerfectPredictionScoresOneEverywhere) {
  std::mt19937 rng(3);
  MetricCounts total;
  for (int k = 0; k < 3; ++k) {
    const Sample s = RandomSample(&rng, /*perfect=*/true);
    total.Add(Score(s.pred, s.gt, kRes));
  }
  const MetricValues v = Finalize(total);
  for (double x :
       {v.iou_short, v.iou_long, v.vpq_short, v.vpq_long, v.vrq_short, v.vrq_long, v.vsq_short, v.vsq_long}) {
    EXPECT_DOUBLE_EQ(x, 1.0);
  }
  EXPECT_EQ(total.long_range.pq_fp, 0);
  EXPECT_EQ(total.long_range.pq_fn, 0);
}

TEST(BevMetricsTest, IdentitySwitchLowersVpqByTheProtocolAmount) {
  std::mt19937 rng(5);
  const Sample s = RandomSample(&rng, /*perfect=*/true);
  const MetricCounts base = Score(s.pred, s.gt, kRes);
  const int64_t n = base.long_range.pq_tp;  // all matched, IoU 1
  ASSERT_GT(n, 1);
  // The centre object (GT id 7, in both ranges in every frame) changes id at t = 2.
  at::Tensor pred = s.pred.clone();
  pred[2].masked_fill_(s.gt[2] == 7, 999);
  const MetricCounts sw = Score(pred, s.gt, kRes);
  ExpectPq(sw.long_range, n - 1, 1, 1, static_cast<double>(n - 1));
  // VPQ = (n - 1) / ((n - 1) + 1/2 + 1/2): from 1 down by exactly 1 / n.
  EXPECT_NEAR(Finalize(sw).vpq_long, 1.0 - 1.0 / static_cast<double>(n), 1e-12);
  const int64_t ns = base.short_range.pq_tp;
  EXPECT_NEAR(Finalize(sw).vpq_short, 1.0 - 1.0 / static_cast<double>(ns), 1e-12);
  EXPECT_DOUBLE_EQ(Finalize(sw).iou_long, 1.0);  // semantics unchanged
}

TEST(BevMetricsTest, HdMapIoU) {
  // 40 x 40 @ 1 m: short range = rows/cols 5..34.
  at::Tensor gt = at::zeros({2, kSize, kSize}, at::kByte);
  at::Tensor pred = at::zeros({2, kSize, kSize}, at::kFloat);
  gt[0].slice(0, 10, 12).slice(1, 10, 14).fill_(1);      // drivable: 8 cells
  pred[0].slice(0, 10, 11).slice(1, 10, 14).fill_(0.9);  // 4 of them
  pred[0][0][0] = 0.7;                                   // FP outside the short range
  pred[0][20][20] = 0.6;                                 // FP inside
  gt[1][30][30] = 1;                                     // lane
  pred[1][30][30] = 0.5;                                 // 0.5 is not "on": FN
  const MetricCounts c = ScoreHdMap(pred, gt, MetricOptions{kRes, 30.0});
  EXPECT_EQ(c.hdmap_samples, 1);
  EXPECT_EQ(c.num_samples, 0);
  EXPECT_EQ(c.long_range.hdmap[0].tp, 4);
  EXPECT_EQ(c.long_range.hdmap[0].fp, 2);
  EXPECT_EQ(c.long_range.hdmap[0].fn, 4);
  EXPECT_EQ(c.short_range.hdmap[0].fp, 1);
  const MetricValues v = Finalize(c);
  EXPECT_NEAR(v.drivable_long, 0.4, 1e-12);
  EXPECT_NEAR(v.drivable_short, 4.0 / 9.0, 1e-12);
  EXPECT_DOUBLE_EQ(v.lane_long, 0.0);
  EXPECT_THROW(ScoreHdMap(pred.slice(1, 0, 39), gt, MetricOptions{}), c10::Error);
}

TEST(BevMetricsTest, JsonRoundTripAndSchema) {
  std::mt19937 rng(13);
  MetricCounts c;
  for (int k = 0; k < 2; ++k) {
    const Sample s = RandomSample(&rng);
    c.Add(Score(s.pred, s.gt, kRes));
  }
  at::Tensor hd = at::zeros({2, kSize, kSize}, at::kByte);
  hd[0].slice(0, 0, 20).fill_(1);
  c.Add(ScoreHdMap(hd, hd, MetricOptions{kRes, 30.0}));

  const std::string text = MetricsJson(c);
  auto back = CountsFromJson(text);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(*back == c);

  const auto j = nlohmann::json::parse(text);
  const MetricValues v = Finalize(c);
  EXPECT_EQ(j.at("num_samples").get<int64_t>(), 2);
  EXPECT_DOUBLE_EQ(j.at("vpq").at("long").get<double>(), v.vpq_long);
  EXPECT_DOUBLE_EQ(j.at("iou").at("short").get<double>(), v.iou_short);
  for (const char* m : {"iou", "vpq", "vrq", "vsq"}) {
    for (const char* r : {"short", "long"}) {
      const double x = j.at(m).at(r).get<double>();
      EXPECT_GE(x, 0.0);
      EXPECT_LE(x, 1.0);
      EXPECT_EQ(j.at("per_frame").at(m).at(r).size(), static_cast<size_t>(kFrames));
    }
  }
  EXPECT_DOUBLE_EQ(j.at("hdmap_iou").at("drivable").at("long").get<double>(), 1.0);

  EXPECT_FALSE(CountsFromJson("{").ok());
  EXPECT_FALSE(CountsFromJson(R"({"counts": {"num_samples": 1}})").ok());
}

TEST(BevMetricsTest, MarkdownShowsPercentages) {
  MetricCounts c = SwitchCase({1, 1, 2});  // VPQ 66.7, VSQ 100.0, IoU 100.0
  const std::string md = MetricsMarkdown(Finalize(c), "tc6");
  EXPECT_NE(md.find("| Method | Samples | IoU Short | IoU Long | VPQ Short | VPQ Long |"), std::string::npos) << md;
  EXPECT_NE(md.find("| tc6 | 1 | 100.0 | 100.0 | 66.7 | 66.7 | 66.7 | 66.7 | 100.0 | 100.0 |"), std::string::npos)
      << md;
  EXPECT_EQ(md.find("Drivable"), std::string::npos);  // no hd map scored
}

}  // namespace
}  // namespace tbp::eval
