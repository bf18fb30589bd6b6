// `tbp labels --dataroot D --version V --split S --out DIR [--warp fiery|rigid]
//  [--keep-invisible] [--fail-fast] [--threads N] [--range M --resolution R]`: FIERY-protocol labels for every sample
//  of a split
// whose full window (3 past + 4 future key frames) exists, one folder per sample token
// (shapes for the default grid, --range 50 --resolution 0.5):
//   segmentation.npy uint8 [5,200,200]   instance.npy int32 [5,200,200] (0 = background)
//   centerness.npy float32 [5,1,200,200] offset.npy, flow.npy float32 [5,2,200,200]
//   hdmap.npy uint8 [2,200,200] (drivable area, lane)
// plus DIR/manifest.jsonl: one line per sample of the split, "done", "failed" (reason) or
// "skipped" (why it has no full window). Exit 0, 3 when some sample failed, 2 on bad input.
// SIGINT/SIGTERM: the samples being labelled finish, the others are "cancelled" in the
// manifest, and the command exits 130/143.
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>

#include "apps/tbp/commands.h"
#include "apps/tbp/interrupt.h"
#include "apps/tbp/progress.h"
#include "core/catch_exceptions.h"
#include "core/npy_tensor.h"
#include "core/shard_outputs.h"
#include "data/labels/dataset_labels.h"
#include "data/labels/label_tensors.h"
#include "data/nuscenes/splits.h"

namespace tbp::app {
namespace {
namespace fs = std::filesystem;

struct LabelsArgs {
  std::string dataroot, version = "v1.0-trainval", split, out, warp = "fiery";
  bool keep_invisible = false;
  bool fail_fast = false;
  int threads = 0;
  double range = 50.0, resolution = 0.5;
};

Status WriteSampleLabels(const std::string& dir, const labels::SampleLabelTensors& l, const at::Tensor& hdmap) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return NotFoundError("cannot create " + dir + ": " + ec.message());
  TBP_RETURN_IF_ERROR(WriteNpy(dir + "/segmentation.npy", l.segmentation));
  TBP_RETURN_IF_ERROR(WriteNpy(dir + "/instance.npy", l.instance));
  TBP_RETURN_IF_ERROR(WriteNpy(dir + "/centerness.npy", l.centerness));
  TBP_RETURN_IF_ERROR(WriteNpy(dir + "/offset.npy", l.offset));
  TBP_RETURN_IF_ERROR(WriteNpy(dir + "/flow.npy", l.flow));
  return WriteNpy(dir + "/hdmap.npy", hdmap);
}

// The split's scenes in the database they come from.
struct SplitScenes {
  std::unique_ptr<nuscenes::Database> db;
  std::vector<nuscenes::Row> scenes;
};

// Loads the database and the split's scenes; errors are printed (bad input, exit 2).
std::optional<SplitScenes> LoadSplit(const LabelsArgs& args) {
  auto db = nuscenes::Database::Load(args.dataroot, args.version);
  if (!db.ok()) {
    std::cerr << "tbp labels: " << db.status().message() << "\n";
    return std::nullopt;
  }
  auto splits = nuscenes::Splits::Load(args.dataroot, args.version);
  if (!splits.ok()) {
    std::cerr << "tbp labels: " << splits.status().message() << "\n";
    return std::nullopt;
  }
  auto scenes = nuscenes::SplitSceneRows(**db, *splits, args.split);
  if (!scenes.ok()) {
    std::cerr << "tbp labels: " << scenes.status().message() << "\n";
    return std::nullopt;
  }
  return SplitScenes{std::move(db).value(), std::move(scenes).value()};
}

// --warp, --range, --resolution and --keep-invisible as label options; errors are printed
// (bad input, exit 2).
std::optional<labels::LabelOptions> LabelOptionsOf(const LabelsArgs& args) {
  if (args.warp != "fiery" && args.warp != "rigid") {
    std::cerr << "tbp labels: --warp must be fiery or rigid, got '" << args.warp << "'\n";
    return std::nullopt;
  }
  if (!(args.range > 0) || !(args.resolution > 0) || std::fmod(2 * args.range, args.resolution) > 1e-9) {
    std::cerr << "tbp labels: --range " << args.range << " and --resolution " << args.resolution
              << " must be positive, with 2 * range a multiple of resolution\n";
    return std::nullopt;
  }
  labels::LabelOptions options;
  options.grid.x = {-args.range, args.range, args.resolution};
  options.grid.y = {-args.range, args.range, args.resolution};
  if (const std::string problem = geometry::GridProblem(options.grid); !problem.empty()) {
    std::cerr << "tbp labels: --range " << args.range << " --resolution " << args.resolution << ": " << problem << "\n";
    return std::nullopt;
  }
  options.warp = args.warp == "rigid" ? labels::WarpMode::kRigid : labels::WarpMode::kFieryExact;
  options.filter_invisible = !args.keep_invisible;
  return options;
}

// What labelling each sample reads; shared by the worker threads.
struct LabelJob {
  const LabelsArgs& args;
  const nuscenes::Database& db;
  const labels::LabelOptions& options;
  labels::MapCache* maps;
};

// One sample's labels and hd map, written to its folder under --out.
Status LabelSample(const LabelJob& job, nuscenes::Row sample, const std::string& token) {
  TBP_ASSIGN_OR_RETURN(nuscenes::Window window, nuscenes::WindowOf(job.db, sample));
  const auto frames = labels::WindowFrames(job.db, window);
  TBP_ASSIGN_OR_RETURN(labels::SampleLabelTensors l,
                       labels::BuildLabelTensors(frames, static_cast<int>(window.past.size()) - 1, job.options));
  TBP_ASSIGN_OR_RETURN(auto map, job.maps->ForSample(job.db, sample));
  const at::Tensor hdmap = labels::RasterizeMapTensor(*map, frames[window.past.size() - 1].ego_pose, job.options.grid);
  return WriteSampleLabels((fs::path(job.args.out) / token).string(), l, hdmap);
}

// Labels every windowed sample in parallel; returns their manifest records, in sample order.
// After a failure with --fail-fast, or a signal, the samples not yet begun are recorded
// as not labelled.
std::vector<nlohmann::json> LabelSamples(const LabelJob& job, const std::vector<nuscenes::Row>& samples,
                                         std::atomic<int>* failed) {
  std::vector<nlohmann::json> records(samples.size());
  Progress progress("tbp labels " + job.args.split);
  progress.Start(static_cast<int64_t>(samples.size()));
  InstallInterruptHandlers();
  tbb::task_arena arena(job.args.threads > 0 ? job.args.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, samples.size(), [&](size_t k) {
      const nuscenes::Row sample = samples[k];
      const std::string token(job.db.Str(job.db.sample(sample).token));
      if (job.args.fail_fast && *failed > 0) {
        records[k] = {{"sample_token", token}, {"status", "failed"}, {"reason", "cancelled by --fail-fast"}};
        return;
      }
      if (InterruptSignal() != 0) {
        records[k] = {{"sample_token", token},
                      {"status", "cancelled"},
                      {"reason", std::string("interrupted by ") + InterruptSignalName()}};
        return;
      }
      Status s = CatchExceptions([&]() -> Status { return LabelSample(job, sample, token); }, "sample " + token);
      records[k] = {{"sample_token", token}, {"status", s.ok() ? "done" : "failed"}};
      if (!s.ok()) {
        records[k]["reason"] = s.ToString();
        ++*failed;
      }
      progress.Tick(!s.ok());
    });
  });
  progress.Finish();
  return records;
}

// DIR/manifest.jsonl: the labelled samples' records, then the skipped ones'.
Status WriteManifest(const LabelsArgs& args, const std::vector<nlohmann::json>& records,
                     const nuscenes::WindowedSamples& windowed) {
  std::string manifest;
  for (const auto& r : records) manifest += r.dump() + "\n";
  for (const auto& s : windowed.skipped) {
    manifest += nlohmann::json{{"sample_token", s.token}, {"status", "skipped"}, {"reason", s.reason}}.dump() + "\n";
  }
  std::error_code ignored;
  fs::create_directories(args.out, ignored);
  return WriteFileAtomically((fs::path(args.out) / "manifest.jsonl").string(), manifest);
}

int LabelsMain(const LabelsArgs& args) {
  std::optional<SplitScenes> split = LoadSplit(args);
  if (!split) return 2;
  const std::optional<labels::LabelOptions> options = LabelOptionsOf(args);
  if (!options) return 2;
  const nuscenes::WindowedSamples windowed = nuscenes::SamplesWithFullWindow(*split->db, split->scenes);
  labels::MapCache maps(args.dataroot);
  std::atomic<int> failed{0};
  const std::vector<nlohmann::json> records =
      LabelSamples({args, *split->db, *options, &maps}, windowed.samples, &failed);
  if (Status s = WriteManifest(args, records, windowed); !s.ok()) {
    std::cerr << "tbp labels: " << s.message() << "\n";
    return 1;
  }
  if (InterruptSignal() != 0) {
    int cancelled = 0;
    for (const auto& r : records) cancelled += r["status"] == "cancelled";
    std::cerr << "tbp labels: interrupted by " << InterruptSignalName() << ": " << windowed.samples.size() - cancelled
              << " samples labelled or failed, " << cancelled << " cancelled (see "
              << (fs::path(args.out) / "manifest.jsonl").string() << ")\n";
    return 128 + InterruptSignal();
  }
  std::cout << windowed.samples.size() << " samples labelled into " << args.out << " (" << failed << " failed), "
            << windowed.skipped.size() << " skipped without a full window (see manifest.jsonl)\n";
  return failed > 0 ? 3 : 0;
}

}  // namespace

void AddLabelsCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("labels", "Write FIERY-protocol labels (.npy) for a split");
  static LabelsArgs args;
  cmd->add_option("--dataroot", args.dataroot, "nuScenes root folder")->required();
  cmd->add_option("--version", args.version, "Version folder, e.g. v1.0-mini")->capture_default_str();
  cmd->add_option("--split", args.split, "Split: mini_train, mini_val, train, val or a splits.json name")->required();
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_option("--warp", args.warp, "Future frames into the present: fiery (protocol) or rigid")
      ->capture_default_str();
  cmd->add_flag("--keep-invisible", args.keep_invisible, "Keep vehicles of visibility 0-40 %");
  cmd->add_flag("--fail-fast", args.fail_fast, "Stop labelling at the first failed sample");
  cmd->add_option("--threads", args.threads, "Worker threads (0 = all cores)");
  cmd->add_option("--range", args.range, "BEV half-extent in metres (square grid centred on the ego)")
      ->capture_default_str();
  cmd->add_option("--resolution", args.resolution, "BEV cell size in metres")->capture_default_str();
  cmd->callback([exit_code] { *exit_code = LabelsMain(args); });
}

}  // namespace tbp::app
