#include "stages/metrics/metrics_node.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/device_transfer.h"
#include "core/distributed/launch_environment.h"
#include "core/input_tensor.h"
#include "core/registry.h"
#include "core/run_journal.h"
#include "eval/metrics/tensor_metrics.h"

namespace tbp::stages {

NodeContract MetricsNode::Contract() {
  return NodeContract("Accumulates IoU and VPQ/VRQ/VSQ at short and long range; writes metrics.json at the end.")
      .TensorInput(kPred, "instance: int32[F, X, Y]; segmentation_argmax: uint8[F, X, Y]; hdmap?: any[n_map, Xm, Ym]",
                   "post-processed predictions")
      .TensorInput(kGt,
                   "gt_instance?: int32[Fg, Xg, Yg]; gt_segmentation?: uint8[Fg, Xg, Yg]; gt_hdmap?: any[n_g, Xh, Yh]",
                   "labels: both or neither of instance and segmentation (neither: not scored)")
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
  counts_.clear();
  not_scored_.clear();
  if (out_dir_.empty()) return OkStatus();
  std::error_code ignored;
  std::filesystem::create_directories(out_dir_, ignored);
  journal_path_ = (std::filesystem::path(out_dir_) / ShardedName("metric_counts.jsonl", shard_)).string();
  const bool resume = ctx.params().Get(kResumeParam) == "1";
  if (resume && std::filesystem::exists(journal_path_)) TBP_RETURN_IF_ERROR(LoadJournal());
  // A resumed run appends; the lines it writes for samples it runs again win when read.
  journal_ = std::fopen(journal_path_.c_str(), resume ? "a" : "w");
  TBP_RET_CHECK(journal_ != nullptr, "cannot write " << journal_path_ << ": " << std::strerror(errno));
  return OkStatus();
}

Status MetricsNode::LoadJournal() {
  std::ifstream in(journal_path_, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t start = 0;
  for (int line_number = 1; start < text.size(); ++line_number) {
    const size_t end = text.find('\n', start);
    if (end == std::string::npos) break;  // a line a kill cut short: that sample runs again
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    if (line.empty()) continue;
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    const bool valid = j.is_object() && j.contains("sample_token") && j["sample_token"].is_string();
    TBP_RET_CHECK(valid, journal_path_ << ":" << line_number << ": not a metric_counts line");
    const std::string token = j["sample_token"].get<std::string>();
    if (j.contains("not_scored") && j["not_scored"].is_string()) {
      not_scored_[token] = j["not_scored"].get<std::string>();
      counts_.erase(token);
      continue;
    }
    TBP_RET_CHECK(j.contains("counts"), journal_path_ << ":" << line_number << ": no counts");
    StatusOr<eval::MetricCounts> counts = eval::CountsFromJson(j["counts"].dump());
    TBP_RET_CHECK(counts.ok(), journal_path_ << ":" << line_number << ": " << counts.status().message());
    counts_[token] = *counts;
    not_scored_.erase(token);
  }
  return OkStatus();
}

Status MetricsNode::Record(const std::string& token, const eval::MetricCounts* counts,
                           const std::string& not_scored_reason) {
  if (counts != nullptr) {
    counts_[token] = *counts;
    not_scored_.erase(token);
  } else {
    not_scored_[token] = not_scored_reason;
    counts_.erase(token);
  }
  if (journal_ == nullptr) return OkStatus();
  nlohmann::json line = {{"sample_token", token}};
  if (counts != nullptr) {
    line["counts"] = nlohmann::json::parse(eval::MetricsJson(*counts))["counts"];
  } else {
    line["not_scored"] = not_scored_reason;
  }
  const std::string text = line.dump() + "\n";
  const bool written = std::fwrite(text.data(), 1, text.size(), journal_) == text.size() && std::fflush(journal_) == 0;
  TBP_RET_CHECK(written, "cannot append to " << journal_path_ << ": " << std::strerror(errno));
  return OkStatus();
}

Status MetricsNode::Process(ProcessContext& ctx) {
  // Host copies (no copy when already there: after PostprocessNode and LabelsNode, always).
  const PacketPtr gt_packet = OnHost(ctx.InputPtr(kGt));
  const Packet& gt = *gt_packet;
  if (gt.Find("gt_instance") == nullptr) {
    return Record(ctx.meta().sample_token(), nullptr, "no full window of past and future key frames in its scene");
  }
  const PacketPtr pred_packet = OnHost(ctx.InputPtr(kPred));
  const Packet& pred = *pred_packet;
  // The ports' types checked the predictions and gt_instance; gt_segmentation must come with it.
  const at::Tensor pred_instance = pred.Find("instance")->tensor;
  const at::Tensor pred_segmentation = pred.Find("segmentation_argmax")->tensor;
  const at::Tensor gt_instance = gt.Find("gt_instance")->tensor;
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
  return Record(ctx.meta().sample_token(), &sample, "");
}

Status MetricsNode::Close(CloseContext&) {
  if (journal_ != nullptr) std::fclose(journal_);
  journal_ = nullptr;
  if (out_dir_.empty()) return OkStatus();
  eval::MetricCounts total;
  for (const auto& [token, sample] : counts_) total.Add(sample);
  nlohmann::json j = nlohmann::json::parse(eval::MetricsJson(total));
  j["not_scored"] = nlohmann::json::array();
  // Samples arrive in any order when the graph runs several at once; sorted by token (as
  // `tbp metrics` writes them), the file is the same on every run.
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
