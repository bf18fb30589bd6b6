#include "eval/metrics/tensor_metrics.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <sstream>
#include <utility>

namespace tbp::eval {
namespace {

bool IsIntegral(const at::Tensor& t) { return at::isIntegralType(t.scalar_type(), /*includeBool=*/true); }

std::string ShapeOf(const at::Tensor& t) {
  std::ostringstream os;
  os << t.sizes();
  return os.str();
}

// The tensor as dense int32 and a view of it; the tensor keeps the memory alive.
std::pair<at::Tensor, IdMaps> AsIdMaps(const at::Tensor& t) {
  at::Tensor dense = t.to(at::kInt).contiguous();
  return {dense, IdMaps::Dense(dense.data_ptr<int32_t>(), dense.size(0), dense.size(1), dense.size(2))};
}

std::pair<at::Tensor, BinaryMaps> OnCells(const at::Tensor& map) {
  at::Tensor on = (at::isFloatingType(map.scalar_type()) ? map > 0.5 : map != 0).to(at::kByte).contiguous();
  return {on, BinaryMaps::Dense(on.data_ptr<uint8_t>(), on.size(0), on.size(1), on.size(2))};
}

}  // namespace

Status ValidateSample(const at::Tensor& pred_instance, const at::Tensor& pred_segmentation,
                      const at::Tensor& gt_instance, const at::Tensor& gt_segmentation) {
  const std::pair<const char*, const at::Tensor*> maps[] = {{"pred instance", &pred_instance},
                                                            {"pred segmentation", &pred_segmentation},
                                                            {"gt instance", &gt_instance},
                                                            {"gt segmentation", &gt_segmentation}};
  TBP_RET_CHECK(gt_instance.defined() && gt_instance.dim() == 3,
                "gt instance must be [T, X, Y], got " << (gt_instance.defined() ? ShapeOf(gt_instance) : "none"));
  for (const auto& [name, t] : maps) {
    TBP_RET_CHECK(t->defined(), name << " map is missing");
    TBP_RET_CHECK(t->sizes() == gt_instance.sizes(),
                  name << " has shape " << ShapeOf(*t) << ", expected " << ShapeOf(gt_instance));
    TBP_RET_CHECK(IsIntegral(*t), name << " must have an integer dtype, got " << t->scalar_type());
  }
  return OkStatus();
}

MetricCounts ScoreSample(const at::Tensor& pred_instance, const at::Tensor& pred_segmentation,
                         const at::Tensor& gt_instance, const at::Tensor& gt_segmentation,
                         const MetricOptions& options) {
  const Status valid = ValidateSample(pred_instance, pred_segmentation, gt_instance, gt_segmentation);
  TORCH_CHECK(valid.ok(), "ScoreSample: ", valid.message());
  const auto pi = AsIdMaps(pred_instance), ps = AsIdMaps(pred_segmentation);
  const auto gi = AsIdMaps(gt_instance), gs = AsIdMaps(gt_segmentation);
  StatusOr<MetricCounts> counts = ScoreSample(pi.second, ps.second, gi.second, gs.second, options);
  TORCH_CHECK(counts.ok(), "ScoreSample: ", counts.status().message());
  return std::move(counts).value();
}

MetricCounts ScoreHdMap(const at::Tensor& pred_hdmap, const at::Tensor& gt_hdmap, const MetricOptions& options) {
  TORCH_CHECK(gt_hdmap.dim() == 3 && gt_hdmap.size(0) == 2, "ScoreHdMap: gt hd map must be [2, X, Y], got ",
              gt_hdmap.sizes());
  TORCH_CHECK(pred_hdmap.sizes() == gt_hdmap.sizes(), "ScoreHdMap: pred hd map has shape ", pred_hdmap.sizes(),
              ", expected ", gt_hdmap.sizes());
  const auto p = OnCells(pred_hdmap), g = OnCells(gt_hdmap);
  StatusOr<MetricCounts> counts = ScoreHdMap(p.second, g.second, options);
  TORCH_CHECK(counts.ok(), "ScoreHdMap: ", counts.status().message());
  return std::move(counts).value();
}

}  // namespace tbp::eval
