#include "eval/metrics/bev_metrics.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <unordered_map>
#include <utility>

namespace tbp::eval {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;  // output keys in the schema's order

// Per-frame vehicle IoU counts of two class maps [T, X, Y] into per_frame[t].
void CountSemantic(const IdMaps& pred_seg, const IdMaps& gt_seg, std::vector<Counts>* per_frame) {
  for (int64_t t = 0; t < gt_seg.depth; ++t) {
    int64_t tp = 0, fp = 0, fn = 0;
    for (int64_t r = 0; r < gt_seg.rows; ++r) {
      for (int64_t c = 0; c < gt_seg.cols; ++c) {
        const bool p = pred_seg.at(t, r, c) == 1, g = gt_seg.at(t, r, c) == 1;
        tp += p && g;
        fp += p && !g;
        fn += !p && g;
      }
    }
    (*per_frame)[t].iou_tp += tp;
    (*per_frame)[t].iou_fp += fp;
    (*per_frame)[t].iou_fn += fn;
  }
}

// One frame t of VPQ: match segments, apply the identity-switch rule against `mapping`
// (GT id -> pred id of this sample so far), count into `c`.
void CountPanopticFrame(const IdMaps& pred, const IdMaps& gt, int64_t t, std::unordered_map<int32_t, int32_t>* mapping,
                        Counts* c) {
  std::unordered_map<int32_t, int64_t> gt_area, pred_area;
  std::unordered_map<uint64_t, int64_t> inter;  // key: gt id << 32 | pred id
  for (int64_t r = 0; r < gt.rows; ++r) {
    for (int64_t k = 0; k < gt.cols; ++k) {
      const int32_t g = gt.at(t, r, k), p = pred.at(t, r, k);
      if (g > 0) ++gt_area[g];
      if (p > 0) ++pred_area[p];
      if (g > 0 && p > 0) ++inter[(uint64_t{static_cast<uint32_t>(g)} << 32) | static_cast<uint32_t>(p)];
    }
  }
  // Segments are disjoint, so each GT and each pred id is in at most one match; sorting
  // only makes the order of IoU additions reproducible.
  struct Match {
    int32_t g, p;
    int64_t inter, uni;
  };
  std::vector<Match> matches;
  for (const auto& [key, in] : inter) {
    const auto g = static_cast<int32_t>(key >> 32);
    const auto p = static_cast<int32_t>(key & 0xffffffffu);
    const int64_t uni = gt_area[g] + pred_area[p] - in;
    if (2 * in > uni) matches.push_back({g, p, in, uni});  // IoU > 0.5, strict (TC3)
  }
  std::sort(matches.begin(), matches.end(), [](const Match& a, const Match& b) { return a.g < b.g; });
  for (const Match& m : matches) {
    auto it = mapping->find(m.g);
    if (it != mapping->end() && it->second != m.p) {  // identity switch (TC6, TC9)
      ++c->pq_fn;
      ++c->pq_fp;
      it->second = m.p;
    } else {
      ++c->pq_tp;
      c->pq_iou_sum += static_cast<double>(m.inter) / static_cast<double>(m.uni);
      (*mapping)[m.g] = m.p;
    }
  }
  const auto matched = static_cast<int64_t>(matches.size());
  c->pq_fn += static_cast<int64_t>(gt_area.size()) - matched;
  c->pq_fp += static_cast<int64_t>(pred_area.size()) - matched;
}

// Counts of one range of one sample: maps already cropped to the range.
RangeCounts ScoreRange(const IdMaps& pred_inst, const IdMaps& pred_seg, const IdMaps& gt_inst, const IdMaps& gt_seg) {
  RangeCounts r;
  r.per_frame.resize(gt_inst.depth);
  CountSemantic(pred_seg, gt_seg, &r.per_frame);
  std::unordered_map<int32_t, int32_t> mapping;  // one sample: reset here (TC8), kept over t (TC9)
  for (int64_t t = 0; t < gt_inst.depth; ++t) CountPanopticFrame(pred_inst, gt_inst, t, &mapping, &r.per_frame[t]);
  for (const Counts& f : r.per_frame) r.Counts::Add(f);
  return r;
}

SemanticCounts CountBinary(const BinaryMaps& p, const BinaryMaps& g, int64_t layer) {
  SemanticCounts c;
  for (int64_t r = 0; r < g.rows; ++r) {
    for (int64_t k = 0; k < g.cols; ++k) {
      const bool on_p = p.at(layer, r, k) != 0, on_g = g.at(layer, r, k) != 0;
      c.tp += on_p && on_g;
      c.fp += on_p && !on_g;
      c.fn += !on_p && on_g;
    }
  }
  return c;
}

std::string ShapeOf(const MapStack<int32_t>& m) {
  return StrCat() << "[" << m.depth << ", " << m.rows << ", " << m.cols << "]";
}

// --- JSON -----------------------------------------------------------------------------

OrderedJson CountsToJson(const Counts& c) {
  return {{"iou_tp", c.iou_tp}, {"iou_fp", c.iou_fp}, {"iou_fn", c.iou_fn},        {"pq_tp", c.pq_tp},
          {"pq_fp", c.pq_fp},   {"pq_fn", c.pq_fn},   {"pq_iou_sum", c.pq_iou_sum}};
}

OrderedJson RangeToJson(const RangeCounts& r) {
  OrderedJson j = CountsToJson(r);
  j["per_frame"] = OrderedJson::array();
  for (const Counts& f : r.per_frame) j["per_frame"].push_back(CountsToJson(f));
  j["hdmap"] = OrderedJson::array();
  for (const SemanticCounts& h : r.hdmap) j["hdmap"].push_back({{"tp", h.tp}, {"fp", h.fp}, {"fn", h.fn}});
  return j;
}

int64_t NonNegative(const Json& j, const char* key) {
  const auto v = j.at(key).get<int64_t>();
  if (v < 0) throw std::invalid_argument(std::string(key) + " is negative");
  return v;
}

Counts CountsFrom(const Json& j) {
  Counts c;
  c.iou_tp = NonNegative(j, "iou_tp");
  c.iou_fp = NonNegative(j, "iou_fp");
  c.iou_fn = NonNegative(j, "iou_fn");
  c.pq_tp = NonNegative(j, "pq_tp");
  c.pq_fp = NonNegative(j, "pq_fp");
  c.pq_fn = NonNegative(j, "pq_fn");
  c.pq_iou_sum = j.at("pq_iou_sum").get<double>();
  return c;
}

RangeCounts RangeFrom(const Json& j) {
  RangeCounts r;
  static_cast<Counts&>(r) = CountsFrom(j);
  if (j.contains("per_frame")) {
    for (const Json& f : j.at("per_frame")) r.per_frame.push_back(CountsFrom(f));
  }
  if (j.contains("hdmap")) {
    const Json& h = j.at("hdmap");
    if (h.size() != r.hdmap.size()) throw std::invalid_argument("hdmap must list 2 layers");
    for (size_t k = 0; k < r.hdmap.size(); ++k) {
      r.hdmap[k] = {NonNegative(h[k], "tp"), NonNegative(h[k], "fp"), NonNegative(h[k], "fn")};
    }
  }
  return r;
}

std::string Percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", 100.0 * v);
  return buf;
}

}  // namespace

// --- counts ---------------------------------------------------------------------------

void Counts::Add(const Counts& o) {
  iou_tp += o.iou_tp;
  iou_fp += o.iou_fp;
  iou_fn += o.iou_fn;
  pq_tp += o.pq_tp;
  pq_fp += o.pq_fp;
  pq_fn += o.pq_fn;
  pq_iou_sum += o.pq_iou_sum;
}

bool Counts::operator==(const Counts& o) const {
  return iou_tp == o.iou_tp && iou_fp == o.iou_fp && iou_fn == o.iou_fn && pq_tp == o.pq_tp && pq_fp == o.pq_fp &&
         pq_fn == o.pq_fn && pq_iou_sum == o.pq_iou_sum;
}

void SemanticCounts::Add(const SemanticCounts& o) {
  tp += o.tp;
  fp += o.fp;
  fn += o.fn;
}

bool SemanticCounts::operator==(const SemanticCounts& o) const { return tp == o.tp && fp == o.fp && fn == o.fn; }

void RangeCounts::Add(const RangeCounts& o) {
  Counts::Add(o);
  // Samples of different lengths still sum: frame t adds to frame t.
  if (per_frame.size() < o.per_frame.size()) per_frame.resize(o.per_frame.size());
  for (size_t t = 0; t < o.per_frame.size(); ++t) per_frame[t].Add(o.per_frame[t]);
  for (size_t k = 0; k < hdmap.size(); ++k) hdmap[k].Add(o.hdmap[k]);
}

bool RangeCounts::operator==(const RangeCounts& o) const {
  return Counts::operator==(o) && per_frame == o.per_frame && hdmap == o.hdmap;
}

void MetricCounts::Add(const MetricCounts& o) {
  short_range.Add(o.short_range);
  long_range.Add(o.long_range);
  num_samples += o.num_samples;
  hdmap_samples += o.hdmap_samples;
}

bool MetricCounts::operator==(const MetricCounts& o) const {
  return short_range == o.short_range && long_range == o.long_range && num_samples == o.num_samples &&
         hdmap_samples == o.hdmap_samples;
}

// --- scoring --------------------------------------------------------------------------

CropWindow ShortRangeCrop(int64_t rows, int64_t cols, const MetricOptions& options) {
  const auto cells = static_cast<int64_t>(std::nearbyint(options.short_range_m / options.resolution));
  CropWindow w;
  w.rows = std::clamp<int64_t>(cells, 0, rows);
  w.cols = std::clamp<int64_t>(cells, 0, cols);
  w.row0 = (rows - w.rows) / 2;
  w.col0 = (cols - w.cols) / 2;
  return w;
}

StatusOr<MetricCounts> ScoreSample(const IdMaps& pred_instance, const IdMaps& pred_segmentation,
                                   const IdMaps& gt_instance, const IdMaps& gt_segmentation,
                                   const MetricOptions& options) {
  const std::pair<const char*, const IdMaps*> maps[] = {{"pred instance", &pred_instance},
                                                        {"pred segmentation", &pred_segmentation},
                                                        {"gt segmentation", &gt_segmentation}};
  for (const auto& [name, m] : maps) {
    TBP_RET_CHECK(m->SameShape(gt_instance),
                  name << " has shape " << ShapeOf(*m) << ", expected " << ShapeOf(gt_instance));
  }
  MetricCounts counts;
  counts.num_samples = 1;
  counts.long_range = ScoreRange(pred_instance, pred_segmentation, gt_instance, gt_segmentation);
  const CropWindow w = ShortRangeCrop(gt_instance.rows, gt_instance.cols, options);
  counts.short_range =
      ScoreRange(pred_instance.Crop(w), pred_segmentation.Crop(w), gt_instance.Crop(w), gt_segmentation.Crop(w));
  return counts;
}

StatusOr<MetricCounts> ScoreHdMap(const BinaryMaps& pred_hdmap, const BinaryMaps& gt_hdmap,
                                  const MetricOptions& options) {
  TBP_RET_CHECK(gt_hdmap.depth == 2, "gt hd map must have 2 layers (drivable, lane), got " << gt_hdmap.depth);
  TBP_RET_CHECK(pred_hdmap.SameShape(gt_hdmap),
                "pred hd map has shape [" << pred_hdmap.depth << ", " << pred_hdmap.rows << ", " << pred_hdmap.cols
                                          << "], expected [2, " << gt_hdmap.rows << ", " << gt_hdmap.cols << "]");
  const CropWindow w = ShortRangeCrop(gt_hdmap.rows, gt_hdmap.cols, options);
  MetricCounts counts;
  counts.hdmap_samples = 1;
  for (int64_t k = 0; k < 2; ++k) {
    counts.long_range.hdmap[k] = CountBinary(pred_hdmap, gt_hdmap, k);
    counts.short_range.hdmap[k] = CountBinary(pred_hdmap.Crop(w), gt_hdmap.Crop(w), k);
  }
  return counts;
}

// --- values ---------------------------------------------------------------------------

double IoUOf(int64_t tp, int64_t fp, int64_t fn) {
  const int64_t den = tp + fp + fn;
  return den > 0 ? static_cast<double>(tp) / static_cast<double>(den) : 0.0;  // "absent score" 0
}

namespace {
double PqDen(const Counts& c) {
  return std::max(
      static_cast<double>(c.pq_tp) + 0.5 * static_cast<double>(c.pq_fp) + 0.5 * static_cast<double>(c.pq_fn), 1.0);
}
}  // namespace

double VpqOf(const Counts& c) { return c.pq_iou_sum / PqDen(c); }
double VrqOf(const Counts& c) { return static_cast<double>(c.pq_tp) / PqDen(c); }
double VsqOf(const Counts& c) { return c.pq_iou_sum / std::max(static_cast<double>(c.pq_tp), 1.0); }

MetricValues Finalize(const MetricCounts& c) {
  MetricValues v;
  const RangeCounts& s = c.short_range;
  const RangeCounts& l = c.long_range;
  v.iou_short = IoUOf(s.iou_tp, s.iou_fp, s.iou_fn);
  v.iou_long = IoUOf(l.iou_tp, l.iou_fp, l.iou_fn);
  v.vpq_short = VpqOf(s);
  v.vpq_long = VpqOf(l);
  v.vrq_short = VrqOf(s);
  v.vrq_long = VrqOf(l);
  v.vsq_short = VsqOf(s);
  v.vsq_long = VsqOf(l);
  v.num_samples = c.num_samples;
  v.drivable_short = IoUOf(s.hdmap[0].tp, s.hdmap[0].fp, s.hdmap[0].fn);
  v.drivable_long = IoUOf(l.hdmap[0].tp, l.hdmap[0].fp, l.hdmap[0].fn);
  v.lane_short = IoUOf(s.hdmap[1].tp, s.hdmap[1].fp, s.hdmap[1].fn);
  v.lane_long = IoUOf(l.hdmap[1].tp, l.hdmap[1].fp, l.hdmap[1].fn);
  v.hdmap_samples = c.hdmap_samples;
  return v;
}

std::string MetricsJson(const MetricCounts& c) {
  const MetricValues v = Finalize(c);
  OrderedJson j;
  j["iou"] = {{"short", v.iou_short}, {"long", v.iou_long}};
  j["vpq"] = {{"short", v.vpq_short}, {"long", v.vpq_long}};
  j["vrq"] = {{"short", v.vrq_short}, {"long", v.vrq_long}};
  j["vsq"] = {{"short", v.vsq_short}, {"long", v.vsq_long}};
  j["num_samples"] = c.num_samples;
  OrderedJson per_frame;
  for (const auto& [name, range] : {std::pair<const char*, const RangeCounts*>{"short", &c.short_range},
                                    std::pair<const char*, const RangeCounts*>{"long", &c.long_range}}) {
    OrderedJson iou = OrderedJson::array(), vpq = OrderedJson::array(), vrq = OrderedJson::array(),
                vsq = OrderedJson::array();
    for (const Counts& f : range->per_frame) {
      iou.push_back(IoUOf(f.iou_tp, f.iou_fp, f.iou_fn));
      vpq.push_back(VpqOf(f));
      vrq.push_back(VrqOf(f));
      vsq.push_back(VsqOf(f));
    }
    per_frame["iou"][name] = iou;
    per_frame["vpq"][name] = vpq;
    per_frame["vrq"][name] = vrq;
    per_frame["vsq"][name] = vsq;
  }
  j["per_frame"] = per_frame;
  if (c.hdmap_samples > 0) {
    j["hdmap_iou"] = {{"drivable", {{"short", v.drivable_short}, {"long", v.drivable_long}}},
                      {"lane", {{"short", v.lane_short}, {"long", v.lane_long}}},
                      {"num_samples", c.hdmap_samples}};
  }
  j["counts"] = {{"num_samples", c.num_samples},
                 {"hdmap_samples", c.hdmap_samples},
                 {"short", RangeToJson(c.short_range)},
                 {"long", RangeToJson(c.long_range)}};
  return j.dump(2);
}

StatusOr<MetricCounts> CountsFromJson(const std::string& text) {
  try {
    const Json doc = Json::parse(text);
    const Json& j = doc.contains("counts") ? doc.at("counts") : doc;
    MetricCounts c;
    c.num_samples = NonNegative(j, "num_samples");
    c.hdmap_samples = j.contains("hdmap_samples") ? NonNegative(j, "hdmap_samples") : 0;
    c.short_range = RangeFrom(j.at("short"));
    c.long_range = RangeFrom(j.at("long"));
    return c;
  } catch (const std::exception& e) {
    return InvalidArgumentError(std::string("metrics counts: ") + e.what());
  }
}

std::string MetricsMarkdown(const MetricValues& v, const std::string& method) {
  std::ostringstream os;
  os << "| Method | Samples | IoU Short | IoU Long | VPQ Short | VPQ Long | VRQ Short | VRQ Long | VSQ Short | "
        "VSQ Long |\n"
     << "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
     << "| " << method << " | " << v.num_samples << " | " << Percent(v.iou_short) << " | " << Percent(v.iou_long)
     << " | " << Percent(v.vpq_short) << " | " << Percent(v.vpq_long) << " | " << Percent(v.vrq_short) << " | "
     << Percent(v.vrq_long) << " | " << Percent(v.vsq_short) << " | " << Percent(v.vsq_long) << " |\n";
  if (v.hdmap_samples > 0) {
    os << "\n| Method | Samples | Drivable Short | Drivable Long | Lane Short | Lane Long |\n"
       << "|---|---:|---:|---:|---:|---:|\n"
       << "| " << method << " | " << v.hdmap_samples << " | " << Percent(v.drivable_short) << " | "
       << Percent(v.drivable_long) << " | " << Percent(v.lane_short) << " | " << Percent(v.lane_long) << " |\n";
  }
  return os.str();
}

}  // namespace tbp::eval
