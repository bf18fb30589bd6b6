// `tbp metrics --pred P --gt G --out metrics.json [--resolution 0.5] [--short-range 30]
//  [--threads N]`: FIERY's BEV metrics (docs/evaluation.md) of one folder of post-processed
// predictions against one of labels, both laid out like `tbp labels` (one folder per sample
// token with instance.npy int32 [T,X,Y] and segmentation.npy uint8 [T,X,Y]; hdmap.npy
// [2,X,Y] scored too where both have it). Scores the tokens present in both and names the
// ones it could not score, so any tool's outputs can be scored against the same labels.
// A prediction folder may instead hold a model's raw heads, as `tbp eval` writes them beside
// its instances (segmentation.npy float [T,2,X,Y], centerness.npy [T,1,X,Y], offset.npy and
// flow.npy [T,2,X,Y]): those are post-processed first with FIERY's procedure
// (eval/postprocess/instance_postprocess.h), so saved outputs, tbp's or another
// implementation's, are re-scored without running the model. --centre-threshold and
// --nms-kernel change that post-processing for studies of it, and --future-instances flow-warp
// makes the future frames by moving the present instances with the flow; the defaults are
// FIERY's, and the protocol's numbers are made with them.
// Writes metrics.json (values and summable counts, eval/metrics/bev_metrics.h) and a
// Markdown table beside it (same name, .md), and prints the table.
// Exit 0, 1 when no sample could be scored, 2 on a bad command line or missing folder.
// SIGINT/SIGTERM: scoring stops, no metrics.json is written (it would cover part of the
// folders only) and the command exits 130/143.
//
// `tbp metrics --merge DIR... --out OUT`: the shards of a sharded `tbp eval` (--shard I/N
// jobs, or a torchrun job's folder) into one: OUT/metrics.json and metrics.md with the
// counts summed (equal to the unsharded run's), and OUT/manifest.jsonl from the shard
// manifests where the folders carry a shard_plan.json. Exit 0; 1 when a shard is missing
// (the merge is still written, naming it); 2 on bad folders.
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <tuple>

#include "apps/tbp/commands.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/shard_merge.h"
#include "core/catch_exceptions.h"
#include "core/npy_tensor.h"
#include "core/shard_outputs.h"
#include "eval/metrics/tensor_metrics.h"
#include "eval/postprocess/instance_postprocess.h"

namespace tbp::app {
namespace {
namespace fs = std::filesystem;

struct MetricsArgs {
  std::string pred, gt, out;
  std::vector<std::string> merge;
  double resolution = 0.5;
  double short_range = 30.0;
  int threads = 0;
  eval::PostprocessParams postprocess;  // for raw heads' folders
  std::string future_instances = "per-frame";
  bool quiet = false;  // ExecuteMetrics for another command: errors only
};

// Names of the sub-folders of `dir` (the sample tokens), sorted; with `npy_only`, only those
// holding a .npy file (a tbp eval folder's instances/ and labels/ are not samples).
std::vector<std::string> TokenDirs(const fs::path& dir, bool npy_only = false) {
  std::vector<std::string> tokens;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_directory()) continue;
    bool has_npy = !npy_only;
    for (auto it = fs::directory_iterator(entry.path()); !has_npy && it != fs::directory_iterator(); ++it) {
      has_npy = it->path().extension() == ".npy";
    }
    if (has_npy) tokens.push_back(entry.path().filename().string());
  }
  std::sort(tokens.begin(), tokens.end());
  return tokens;
}

// A prediction's class map: labels-style [T,X,Y], or a model's [T,C,X,Y] scores (argmax).
at::Tensor ClassMap(const at::Tensor& seg) {
  return seg.dim() == 4 && at::isFloatingType(seg.scalar_type()) ? seg.argmax(1) : seg;
}

struct SampleResult {
  eval::MetricCounts counts;
  std::string error;       // why the sample was not scored; empty when it was
  std::string hd_error;    // why its hd map was not scored, where one side has one
  bool raw_heads = false;  // its prediction was post-processed from raw heads
};

StatusOr<at::Tensor> LoadNpy(const fs::path& dir, const char* name) { return ReadNpy((dir / name).string()); }

// A raw heads' folder (no instance.npy, a centerness.npy): FIERY's post-processing of its
// segmentation, centerness, offset and flow into the {instance, class map} pair.
StatusOr<eval::PostprocessResult> PostprocessRawHeads(const fs::path& dir, const eval::PostprocessParams& params) {
  TBP_ASSIGN_OR_RETURN(at::Tensor segmentation, LoadNpy(dir, "segmentation.npy"));
  TBP_ASSIGN_OR_RETURN(at::Tensor centerness, LoadNpy(dir, "centerness.npy"));
  TBP_ASSIGN_OR_RETURN(at::Tensor offset, LoadNpy(dir, "offset.npy"));
  TBP_ASSIGN_OR_RETURN(at::Tensor flow, LoadNpy(dir, "flow.npy"));
  TBP_RET_CHECK(segmentation.dim() == 4 && segmentation.size(1) == 2, (dir / "segmentation.npy").string()
                                                                          << ": shape " << segmentation.sizes()
                                                                          << ", expected the raw heads' [T, 2, X, Y]");
  const int64_t t = segmentation.size(0), x = segmentation.size(2), y = segmentation.size(3);
  for (const auto& [tensor, name, channels] :
       {std::tuple{&segmentation, "segmentation.npy", 2}, std::tuple{&centerness, "centerness.npy", 1},
        std::tuple{&offset, "offset.npy", 2}, std::tuple{&flow, "flow.npy", 2}}) {
    TBP_RET_CHECK(at::isFloatingType(tensor->scalar_type()),
                  (dir / name).string() << ": dtype " << tensor->scalar_type() << ", expected floating point");
    TBP_RET_CHECK(tensor->sizes() == at::IntArrayRef({t, channels, x, y}),
                  (dir / name).string() << ": shape " << tensor->sizes() << ", expected "
                                        << at::IntArrayRef({t, channels, x, y}) << " (as segmentation.npy)");
  }
  return eval::Postprocess(segmentation, centerness, offset, flow, params);
}

SampleResult ScoreToken(const fs::path& pred_dir, const fs::path& gt_dir, const eval::MetricOptions& options,
                        const eval::PostprocessParams& postprocess) {
  SampleResult r;
  Status s = [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(at::Tensor gt_inst, LoadNpy(gt_dir, "instance.npy"));
    TBP_ASSIGN_OR_RETURN(at::Tensor gt_seg, LoadNpy(gt_dir, "segmentation.npy"));
    at::Tensor pred_inst, pred_seg;
    // What the prediction's maps came from, for the shape errors below.
    fs::path pred_inst_file = pred_dir / "instance.npy", pred_seg_file = pred_dir / "segmentation.npy";
    if (!fs::exists(pred_dir / "instance.npy") && fs::exists(pred_dir / "centerness.npy")) {
      r.raw_heads = true;
      TBP_ASSIGN_OR_RETURN(eval::PostprocessResult post, PostprocessRawHeads(pred_dir, postprocess));
      pred_inst = post.instance;
      pred_seg = post.segmentation;
      pred_inst_file = pred_seg_file = fs::path(pred_dir.string() + " (raw heads, post-processed)");
    } else {
      TBP_ASSIGN_OR_RETURN(pred_inst, LoadNpy(pred_dir, "instance.npy"));
      TBP_ASSIGN_OR_RETURN(pred_seg, LoadNpy(pred_dir, "segmentation.npy"));
      pred_seg = ClassMap(pred_seg);
    }
    const std::pair<const at::Tensor*, fs::path> files[] = {{&gt_inst, gt_dir / "instance.npy"},
                                                            {&gt_seg, gt_dir / "segmentation.npy"},
                                                            {&pred_inst, pred_inst_file},
                                                            {&pred_seg, pred_seg_file}};
    for (const auto& [t, path] : files) {
      std::ostringstream shape, want;
      shape << t->sizes();
      want << gt_inst.sizes();
      TBP_RET_CHECK(gt_inst.dim() == 3, path.string() << ": shape " << shape.str() << ", expected [T, X, Y]");
      TBP_RET_CHECK(t->sizes() == gt_inst.sizes(), path.string() << ": shape " << shape.str() << ", expected "
                                                                 << want.str() << " (as gt instance.npy)");
      TBP_RET_CHECK(at::isIntegralType(t->scalar_type(), true),
                    path.string() << ": dtype " << t->scalar_type() << ", expected an integer type");
    }
    r.counts = eval::ScoreSample(pred_inst, pred_seg, gt_inst, gt_seg, options);
    return OkStatus();
  }();
  if (!s.ok()) {
    r.error = s.message();
    return r;
  }
  const fs::path pred_hd = pred_dir / "hdmap.npy", gt_hd = gt_dir / "hdmap.npy";
  if (fs::exists(pred_hd) && fs::exists(gt_hd)) {
    auto p = ReadNpy(pred_hd.string());
    auto g = ReadNpy(gt_hd.string());
    if (!p.ok() || !g.ok()) {
      r.hd_error = (!p.ok() ? p.status() : g.status()).message();
    } else if (g->dim() != 3 || g->size(0) != 2 || p->sizes() != g->sizes()) {
      std::ostringstream os;
      os << pred_hd.string() << ": shape " << p->sizes() << ", gt " << g->sizes() << ", expected [2, X, Y] both";
      r.hd_error = os.str();
    } else {
      r.counts.Add(eval::ScoreHdMap(*p, *g, options));
    }
  }
  return r;
}

// --merge: shard folders into one.
int MergeMain(const MetricsArgs& args) {
  bool has_plan = false;
  for (const std::string& dir : args.merge) has_plan = has_plan || fs::exists(fs::path(dir) / "shard_plan.json");
  int code = 0;
  // A sharded tbp run writes manifests only; a sharded tbp eval writes metrics too.
  if (HasShardMetrics(args.merge) || !has_plan) {
    StatusOr<MetricsMerge> metrics = MergeShardMetrics(args.merge, args.out);
    if (!metrics.ok()) {
      std::cerr << "tbp metrics --merge: " << metrics.status().message() << "\n";
      return 2;
    }
    std::cout << "merged metrics of " << metrics->shards - metrics->missing_shards.size() << " of " << metrics->shards
              << " shards: " << metrics->scored_samples << " samples scored; "
              << (fs::path(args.out) / "metrics.json").string() << "\n";
    if (!metrics->missing_shards.empty()) code = 1;
    for (int shard : metrics->missing_shards)
      std::cerr << "tbp metrics --merge: shard " << shard << " has no metrics file\n";
  }
  if (has_plan) {
    StatusOr<ManifestMerge> manifest = MergeShardManifests(args.merge, args.out);
    if (!manifest.ok()) {
      std::cerr << "tbp metrics --merge: " << manifest.status().message() << "\n";
      return 2;
    }
    std::cout << "manifest: " << manifest->Summary() << "; " << (fs::path(args.out) / "manifest.jsonl").string()
              << "\n";
    if (manifest->missing > 0) code = 1;
  }
  return code;
}

// How every sample is scored: the metric options and the post-processing of raw heads.
struct Scoring {
  eval::MetricOptions options;
  eval::PostprocessParams postprocess;
};

// The command line's folders and numbers, checked; errors are printed (exit 2).
std::optional<Scoring> ScoringOf(const MetricsArgs& args) {
  if (args.pred.empty() || args.gt.empty()) {
    std::cerr << "tbp metrics: --pred and --gt are required (or --merge DIR...)\n";
    return std::nullopt;
  }
  for (const auto& [flag, dir] : {std::pair<const char*, std::string>{"--pred", args.pred}, {"--gt", args.gt}}) {
    if (!fs::is_directory(dir)) {
      std::cerr << "tbp metrics: " << flag << " folder '" << dir << "' does not exist\n";
      return std::nullopt;
    }
  }
  if (!(args.resolution > 0) || !(args.short_range > 0)) {
    std::cerr << "tbp metrics: --resolution and --short-range must be positive\n";
    return std::nullopt;
  }
  if (!(args.postprocess.centre_threshold >= 0) || args.postprocess.nms_kernel < 1 ||
      args.postprocess.nms_kernel % 2 == 0) {
    std::cerr << "tbp metrics: --centre-threshold must be at least 0 and --nms-kernel a positive odd number (got "
              << args.postprocess.centre_threshold << ", " << args.postprocess.nms_kernel << ")\n";
    return std::nullopt;
  }
  StatusOr<bool> flow_warp = ParseFlowWarp(args.future_instances);
  if (!flow_warp.ok()) {
    std::cerr << "tbp metrics: " << flow_warp.status().message() << "\n";
    return std::nullopt;
  }
  Scoring scoring;
  scoring.postprocess = args.postprocess;
  if (*flow_warp) scoring.postprocess.future = eval::PostprocessParams::FutureInstances::kFlowWarp;
  scoring.options.resolution = args.resolution;
  scoring.options.short_range_m = args.short_range;
  return scoring;
}

// The tokens both folders hold, and why each other one is not scored.
struct TokenMatch {
  std::vector<std::string> both;
  std::map<std::string, std::string> not_scored;  // token -> reason, sorted by token
};

TokenMatch MatchTokens(const MetricsArgs& args) {
  const std::vector<std::string> gt_tokens = TokenDirs(args.gt), pred_tokens = TokenDirs(args.pred, /*npy_only=*/true);
  TokenMatch match;
  std::set_intersection(gt_tokens.begin(), gt_tokens.end(), pred_tokens.begin(), pred_tokens.end(),
                        std::back_inserter(match.both));
  for (const auto& t : gt_tokens) {
    if (!std::binary_search(match.both.begin(), match.both.end(), t)) match.not_scored[t] = "no prediction folder";
  }
  for (const auto& t : pred_tokens) {
    if (!std::binary_search(match.both.begin(), match.both.end(), t)) match.not_scored[t] = "no ground-truth folder";
  }
  return match;
}

// Scores the tokens in parallel (--threads); after a signal the ones not yet begun are left
// unscored.
std::vector<SampleResult> ScoreTokens(const MetricsArgs& args, const std::vector<std::string>& both,
                                      const Scoring& scoring) {
  std::vector<SampleResult> results(both.size());
  InstallInterruptHandlers();
  tbb::task_arena arena(args.threads > 0 ? args.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, both.size(), [&](size_t k) {
      if (InterruptSignal() != 0) return;
      const Status s = CatchExceptions(
          [&] {
            results[k] = ScoreToken(fs::path(args.pred) / both[k], fs::path(args.gt) / both[k], scoring.options,
                                    scoring.postprocess);
            return OkStatus();
          },
          "scoring " + both[k]);
      if (!s.ok()) results[k].error = s.message();
    });
  });
  return results;
}

// The scored samples' counts and the notes on hd maps that could not be scored.
struct Totals {
  eval::MetricCounts total;
  std::vector<std::string> hd_notes;
};

// Summed in token order, so the floating-point IoU sums do not depend on scheduling. The
// samples that failed join match->not_scored.
Totals SumInTokenOrder(const std::vector<SampleResult>& results, TokenMatch* match) {
  Totals totals;
  for (size_t k = 0; k < match->both.size(); ++k) {
    if (!results[k].error.empty()) {
      match->not_scored[match->both[k]] = results[k].error;
      continue;
    }
    totals.total.Add(results[k].counts);
    if (!results[k].hd_error.empty()) totals.hd_notes.push_back(match->both[k] + ": " + results[k].hd_error);
  }
  return totals;
}

// The post-processing flags change raw heads only: say so when none of the samples has them.
void WarnIfPostprocessUnused(const MetricsArgs& args, const std::vector<SampleResult>& results,
                             const eval::PostprocessParams& postprocess) {
  const bool raw_heads = std::any_of(results.begin(), results.end(), [](const SampleResult& r) { return r.raw_heads; });
  const eval::PostprocessParams fiery;
  if (!raw_heads && (postprocess.centre_threshold != fiery.centre_threshold ||
                     postprocess.nms_kernel != fiery.nms_kernel || postprocess.future != fiery.future)) {
    std::cerr << "tbp metrics: warning: --centre-threshold, --nms-kernel and --future-instances apply to raw heads, "
                 "and no sample of "
              << args.pred << " has them (its instance maps are scored as they are)\n";
  }
}

void ReportScored(std::ostream& report, const Totals& totals, const TokenMatch& match) {
  report << "scored " << totals.total.num_samples << " samples; " << match.not_scored.size() << " not scored"
         << (match.not_scored.empty() ? "" : ":") << "\n";
  for (const auto& [token, reason] : match.not_scored) report << "  " << token << ": " << reason << "\n";
  if (!totals.hd_notes.empty()) {
    report << "hd map not scored for " << totals.hd_notes.size() << " samples:\n";
    for (const auto& n : totals.hd_notes) report << "  " << n << "\n";
  }
}

// --out (metrics.json) and the Markdown table beside it; returns the exit code.
int WriteMetricsFiles(const MetricsArgs& args, const Totals& totals, const TokenMatch& match, std::ostream& report) {
  nlohmann::ordered_json doc = nlohmann::ordered_json::parse(eval::MetricsJson(totals.total));
  doc["resolution"] = args.resolution;
  doc["short_range_m"] = args.short_range;
  doc["not_scored"] = nlohmann::ordered_json::object();
  for (const auto& [token, reason] : match.not_scored) doc["not_scored"][token] = reason;
  const std::string table = eval::MetricsMarkdown(eval::Finalize(totals.total), "tbp");
  const fs::path out(args.out);
  const fs::path md = fs::path(out).replace_extension(".md");
  std::error_code ec;
  if (out.has_parent_path()) fs::create_directories(out.parent_path(), ec);
  for (const Status& s :
       {WriteFileAtomically(out.string(), doc.dump(2) + "\n"), WriteFileAtomically(md.string(), table)}) {
    if (!s.ok()) {
      std::cerr << "tbp metrics: " << s.message() << "\n";
      return 2;
    }
  }
  report << "\n" << table << "\nwrote " << out.string() << " and " << md.string() << "\n";
  return 0;
}

int MetricsMain(const MetricsArgs& args) {
  if (!args.merge.empty()) return MergeMain(args);
  const std::optional<Scoring> scoring = ScoringOf(args);
  if (!scoring) return 2;
  TokenMatch match = MatchTokens(args);
  const std::vector<SampleResult> results = ScoreTokens(args, match.both, *scoring);
  if (InterruptSignal() != 0) {
    std::cerr << "tbp metrics: interrupted by " << InterruptSignalName() << ": no " << args.out
              << " written (it would score part of the folders)\n";
    return 128 + InterruptSignal();
  }
  const Totals totals = SumInTokenOrder(results, &match);
  WarnIfPostprocessUnused(args, results, scoring->postprocess);
  std::ostringstream quiet_sink;
  std::ostream& report = args.quiet ? quiet_sink : std::cout;
  ReportScored(report, totals, match);
  if (totals.total.num_samples == 0) {
    std::cerr << "tbp metrics: no sample could be scored\n";
    return 1;
  }
  return WriteMetricsFiles(args, totals, match, report);
}

}  // namespace

int ExecuteMetrics(const MetricsRequest& request) {
  MetricsArgs args;
  args.pred = request.pred;
  args.gt = request.gt;
  args.out = request.out;
  args.resolution = request.resolution;
  args.future_instances = request.flow_warp ? "flow-warp" : "per-frame";
  args.quiet = request.quiet;
  return MetricsMain(args);
}

void AddMetricsCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand(
      "metrics", "Score predictions against labels: IoU, VPQ, VRQ, VSQ at short and long range (FIERY protocol)");
  static MetricsArgs args;
  cmd->add_option("--pred", args.pred,
                  "Prediction folder laid out like `tbp labels` (<token>/instance.npy, segmentation.npy), or raw "
                  "heads as tbp eval writes them (<token>/segmentation, centerness, offset, flow .npy), "
                  "post-processed first");
  cmd->add_option("--gt", args.gt, "Label folder written by `tbp labels`");
  cmd->add_option("--out", args.out,
                  "metrics.json to write (the Markdown table goes beside it as .md); with --merge, a folder")
      ->required();
  cmd->add_option("--merge", args.merge,
                  "Merge the shard folders of a sharded tbp eval (metrics counts, manifests) into --out");
  cmd->add_option("--resolution", args.resolution,
                  "BEV cell size in metres; label folders do not record it, so give the one they were made with")
      ->capture_default_str();
  cmd->add_option("--short-range", args.short_range, "Side in metres of the central short-range square")
      ->capture_default_str();
  cmd->add_option("--threads", args.threads, "Worker threads (0 = all cores)");
  cmd->add_option("--centre-threshold", args.postprocess.centre_threshold,
                  "Raw heads only: a centre needs centerness above this (FIERY's 0.1 is the protocol)")
      ->capture_default_str();
  cmd->add_option("--nms-kernel", args.postprocess.nms_kernel,
                  "Raw heads only: odd max-pool window of the centre NMS (FIERY's 3 is the protocol)")
      ->capture_default_str();
  cmd->add_option("--future-instances", args.future_instances,
                  "Raw heads only: per-frame (FIERY's decoding, the protocol) or flow-warp (the present instances "
                  "moved by the predicted flow)")
      ->capture_default_str();
  cmd->callback([exit_code] { *exit_code = MetricsMain(args); });
}

}  // namespace tbp::app
