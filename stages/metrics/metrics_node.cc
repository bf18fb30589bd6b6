#include "stages/metrics/metrics_node.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "core/distributed/launch_environment.h"
#include "core/input_tensor.h"
#include "core/registry.h"
#include "eval/metrics/tensor_metrics.h"

namespace tbp::stages {

NodeContract MetricsNode::Contract() {
  return NodeContract("Accumulates IoU and VPQ/VRQ/VSQ at short and long range; writes metrics.json at the end.")
      .Input(kPred, kTensorsType, "instance int32 [F, X, Y], segmentation_argmax uint8 [F, X, Y]")
      .Input(kGt, kTensorsType, "gt_instance, gt_segmentation (none: not scored)")
      .Options<MetricsNodeOptions>()
      .Serial();
}

Status MetricsNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<MetricsNodeOptions>();
  TBP_RET_CHECK(options_.resolution() > 0 && options_.short_range_m() > 0,
                "resolution and short_range_m must be positive");
  out_dir_ = ctx.params().output_dir;
  shard_ = ShardId{};
  if (const std::string shard = ctx.params().Get("shard"); !shard.empty()) {
    TBP_ASSIGN_OR_RETURN(const dist::ShardSpec spec, dist::ParseShard(shard));
    shard_ = ShardId{spec.index, spec.count};
  }
  return OkStatus();
}

Status MetricsNode::Process(ProcessContext& ctx) {
  const Packet& gt = ctx.Input(kGt);
  if (gt.Find("gt_instance") == nullptr) {
    not_scored_.emplace_back(ctx.meta().sample_token(), "no full window of past and future key frames in its scene");
    return OkStatus();
  }
  const Packet& pred = ctx.Input(kPred);
  TBP_ASSIGN_OR_RETURN(at::Tensor pred_instance, InputTensor(pred, kPred, "instance", at::kInt, {{"F"}, {"X"}, {"Y"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor pred_segmentation,
                       InputTensor(pred, kPred, "segmentation_argmax", at::kByte, {{"F"}, {"X"}, {"Y"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor gt_instance, InputTensor(gt, kGt, "gt_instance", at::kInt, {{"F"}, {"X"}, {"Y"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor gt_segmentation,
                       InputTensor(gt, kGt, "gt_segmentation", at::kByte, {{"F"}, {"X"}, {"Y"}}));
  TBP_RET_CHECK(pred_instance.sizes() == gt_instance.sizes(),
                "prediction " << pred_instance.sizes() << " and labels " << gt_instance.sizes()
                              << " differ in shape (same grid and number of future frames in both?)");
  TBP_RETURN_IF_ERROR(eval::ValidateSample(pred_instance, pred_segmentation, gt_instance, gt_segmentation));
  eval::MetricOptions o;
  o.resolution = options_.resolution();
  o.short_range_m = options_.short_range_m();
  eval::MetricCounts sample = eval::ScoreSample(pred_instance, pred_segmentation, gt_instance, gt_segmentation, o);
  // The HD map too, when both sides have one (the heads pass the model's through).
  const NamedTensor* pred_map = pred.Find("hdmap");
  const NamedTensor* gt_map = gt.Find("gt_hdmap");
  if (pred_map != nullptr && gt_map != nullptr && pred_map->tensor.sizes() == gt_map->tensor.sizes()) {
    sample.Add(eval::ScoreHdMap(pred_map->tensor, gt_map->tensor, o));
  }
  counts_[ctx.meta().sample_token()].Add(sample);
  return OkStatus();
}

Status MetricsNode::Close(CloseContext&) {
  if (out_dir_.empty()) return OkStatus();
  eval::MetricCounts total;
  for (const auto& [token, sample] : counts_) total.Add(sample);
  nlohmann::json j = nlohmann::json::parse(eval::MetricsJson(total));
  j["not_scored"] = nlohmann::json::array();
  // Samples arrive in any order when the graph runs several at once; sorted by token (as
  // `tbp metrics` writes them), the file is the same on every run.
  std::sort(not_scored_.begin(), not_scored_.end());
  for (const auto& [token, reason] : not_scored_)
    j["not_scored"].push_back({{"sample_token", token}, {"reason", reason}});
  const std::filesystem::path json_path = std::filesystem::path(out_dir_) / ShardedName(options_.file(), shard_);
  TBP_RETURN_IF_ERROR(WriteFileAtomically(json_path.string(), j.dump(2) + "\n"));
  std::filesystem::path md = json_path;
  md.replace_extension(".md");
  return WriteFileAtomically(md.string(), eval::MetricsMarkdown(eval::Finalize(total)));
}

TBP_REGISTER_NODE(MetricsNode);

}  // namespace tbp::stages
