// `tbp visualize --dataroot D --version V --split S --pred P [--gt G] --out DIR
//  [--max-samples N] [--flow-arrows] [--video] [--cell-pixels K] [--resolution R] [--fps F]`:
// one picture per predicted sample of the split, in scene order (eval/visualize/):
//   DIR/<sample_token>.png  the six cameras, the GT BEV (from G/<token>/, `tbp labels`
//                           layout; "no ground truth" when absent) and the predicted BEV
//                           (P/<token>/ or P/samples/<token>/, with instance.npy), present
//                           dark and future light, HD map underneath, ego in the centre.
//   DIR/<scene_name>.mp4    with --video, one video per scene at --fps (2 = the key-frame
//                           rate), H.264; .avi (MJPG) where the OpenCV build has no MPEG-4 writer.
//   DIR/index.html          every scene's video and pictures, to open in a browser.
// Samples of the split without a prediction folder are counted, not listed; samples whose
// folder cannot be drawn (e.g. raw `tbp run` outputs without instance.npy) are listed with
// the reason. --cell-pixels 0 picks about 400 pixels per BEV panel; --resolution (metres per
// cell) only sizes the ego box. Exit 0 when a picture was written, 1 when none was, 2 on a
// bad command line or dataset.
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include "apps/tbp/commands.h"
#include "apps/tbp/progress.h"
#include "core/shard_outputs.h"
#include "data/nuscenes/splits.h"
#include "eval/visualize/index_page.h"
#include "eval/visualize/sample_picture.h"
#include "eval/visualize/scene_video.h"

namespace tbp::app {
namespace {
namespace fs = std::filesystem;

struct Skipped {
  std::string token, reason;
};

// P/<token>, or P/samples/<token> as TensorDumpNode writes it; "" when neither exists.
std::string PredictionFolder(const std::string& pred, const std::string& token) {
  std::error_code ec;
  for (const fs::path& p : {fs::path(pred) / token, fs::path(pred) / "samples" / token}) {
    if (fs::is_directory(p, ec)) return p.string();
  }
  return "";
}

std::vector<cv::Mat> ReadCameras(const nuscenes::Database& db, nuscenes::Row sample) {
  std::vector<cv::Mat> images;
  for (int i = 0; i < nuscenes::kNumCameras; ++i) {
    const nuscenes::CameraFrame cam = db.Camera(sample, i);
    // A missing image, or one whose filename would leave the dataroot, becomes a "missing"
    // tile rather than a lost picture.
    const StatusOr<std::string> path = cam.sample_data ? db.FilePath(*cam.sample_data) : NotFoundError("no image");
    images.push_back(path.ok() ? cv::imread(*path, cv::IMREAD_COLOR) : cv::Mat());
  }
  return images;
}

// The command line's problem, or "" when the numbers make sense and the folders exist.
std::string ArgumentProblem(const VisualizeArgs& args) {
  if (args.max_samples < 0 || args.cell_pixels < 0 || !(args.resolution > 0) || !(args.fps > 0)) {
    return "--max-samples and --cell-pixels must be >= 0, --resolution and --fps positive";
  }
  std::error_code ec;
  if (!fs::is_directory(args.pred, ec)) return "--pred " + args.pred + " is not a folder";
  if (!args.gt.empty() && !fs::is_directory(args.gt, ec)) return "--gt " + args.gt + " is not a folder";
  return "";
}

struct Item {
  nuscenes::Row scene, sample;
  std::string token, pred_dir;
};

// Every sample of `scenes` with a prediction folder, in scene order (first, so that the
// progress bar knows its length); the others are counted in `without_pred`.
std::vector<Item> WorkList(const nuscenes::Database& db, const std::vector<nuscenes::Row>& scenes,
                           const std::string& pred, int* without_pred) {
  std::vector<Item> items;
  for (nuscenes::Row scene : scenes) {
    for (nuscenes::Row sample : db.SceneSamples(scene)) {
      std::string token(db.Str(db.sample(sample).token));
      std::string pred_dir = PredictionFolder(pred, token);
      if (pred_dir.empty()) {
        ++*without_pred;
      } else {
        items.push_back({scene, sample, std::move(token), std::move(pred_dir)});
      }
    }
  }
  return items;
}

// Draws the work list: a PNG per sample, with --video one video per scene, and the index page;
// collects what could not be drawn, for the report.
class PictureRun {
 public:
  PictureRun(const VisualizeArgs& args, const nuscenes::Database& db) : args_(args), db_(db) {}

  void Draw(const std::vector<Item>& items, Progress& progress) {
    for (size_t k = 0; k < items.size(); ++k) {
      if (args_.max_samples > 0 && written_ >= args_.max_samples) break;
      if (k == 0 || items[k].scene != items[k - 1].scene) StartScene(items[k].scene);
      cv::Mat picture;
      const bool drawn = DrawSample(items[k], &picture);
      progress.Tick(!drawn);
      if (drawn) AddToVideo(picture);
    }
    FinishVideo();
  }

  // The index page of the scenes with pictures; false (after saying why) when it fails.
  bool WriteIndex() {
    index_.erase(std::remove_if(index_.begin(), index_.end(),
                                [](const visualize::IndexScene& scene) { return scene.pictures.empty(); }),
                 index_.end());
    if (written_ == 0) return true;
    if (Status s = visualize::WriteIndexPage(args_.out, "tbp visualize: " + args_.split, index_); !s.ok()) {
      std::cerr << "tbp visualize: " << s.message() << "\n";
      return false;
    }
    return true;
  }

  // The summary and every problem on stdout; the exit code.
  int Report(int without_pred) const {
    std::cout << "tbp visualize: " << written_ << " pictures written into " << args_.out;
    if (args_.video) std::cout << ", " << videos_ << (videos_ == 1 ? " video" : " videos");
    std::cout << "; " << skipped_.size() << " samples skipped, " << without_pred
              << " samples of the split without a prediction folder";
    if (written_ > 0 && without_gt_ > 0) std::cout << ", " << without_gt_ << " drawn without ground truth";
    std::cout << "\n";
    for (const Skipped& s : skipped_) std::cout << "  skipped " << s.token << ": " << s.reason << "\n";
    for (const std::string& g : gt_problems_) std::cout << "  ground truth unreadable, drawn without: " << g << "\n";
    for (const std::string& v : video_lines_) std::cout << "  video " << v << "\n";
    for (const std::string& e : video_errors_) std::cout << "  video failed " << e << "\n";
    if (written_ == 0) {
      std::cerr << "tbp visualize: nothing written (no sample of split " << args_.split << " has a drawable folder in "
                << args_.pred << ")\n";
      return 1;
    }
    return 0;
  }

 private:
  void StartScene(nuscenes::Row scene) {
    FinishVideo();
    scene_name_ = std::string(db_.scene(scene).name);
    index_.push_back({scene_name_, "", {}});
  }

  // The sample's picture, written as <token>.png; false (recorded in skipped_) when it cannot be.
  bool DrawSample(const Item& item, cv::Mat* picture) {
    auto pred = visualize::ReadBevFolder(item.pred_dir, args_.flow_arrows);
    if (!pred.ok()) return Skip(item.token, pred.status().message());
    std::optional<visualize::BevSample> gt;
    if (!args_.gt.empty()) {
      auto g = visualize::ReadBevFolder((fs::path(args_.gt) / item.token).string(), args_.flow_arrows);
      if (g.ok()) {
        gt = std::move(*g);
      } else if (g.status().code() != StatusCode::kNotFound) {
        gt_problems_.push_back(item.token + ": " + g.status().message());
      }
    }
    if (!gt) ++without_gt_;

    visualize::BevRenderOptions options;
    const int64_t cells = std::max(pred->instance.size(1), pred->instance.size(2));
    options.cell_pixels =
        args_.cell_pixels > 0 ? args_.cell_pixels : std::max<int>(1, static_cast<int>(std::lround(400.0 / cells)));
    options.resolution_m = args_.resolution;
    options.flow_arrows = args_.flow_arrows;
    const std::string title =
        scene_name_ + "  sample " + std::to_string(db_.PositionInScene(item.sample)) + "  " + item.token;
    try {
      *picture = visualize::RenderSamplePicture(ReadCameras(db_, item.sample), gt, *pred, title, options);
    } catch (const std::exception& e) {
      return Skip(item.token, e.what());
    }
    const std::string png = (fs::path(args_.out) / (item.token + ".png")).string();
    // Encoded in memory and renamed into place, so a full disk leaves no half picture.
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", *picture, bytes)) return Skip(item.token, "cannot encode " + png);
    if (Status s = WriteFileAtomically(png, std::string(bytes.begin(), bytes.end())); !s.ok()) {
      return Skip(item.token, s.message());
    }
    ++written_;
    index_.back().pictures.push_back(item.token + ".png");
    return true;
  }

  bool Skip(const std::string& token, const std::string& reason) {
    skipped_.push_back({token, reason});
    return false;
  }

  // With --video, the picture as the next frame of the scene's video; a video that cannot be
  // opened is given up for the rest of its scene.
  void AddToVideo(const cv::Mat& picture) {
    if (!args_.video || video_failed_) return;
    if (!video_) {
      video_ = std::make_unique<visualize::SceneVideo>();
      if (Status s = video_->Open((fs::path(args_.out) / (scene_name_ + ".mp4")).string(), args_.fps, picture.size());
          !s.ok()) {
        video_errors_.push_back(scene_name_ + ": " + s.message());
        video_.reset();
        video_failed_ = true;
        return;
      }
    }
    if (Status s = video_->Add(picture); !s.ok()) video_errors_.push_back(scene_name_ + ": " + s.message());
  }

  // Closes the current scene's video, if any.
  void FinishVideo() {
    if (video_ && video_->frames() > 0) {
      if (Status s = video_->Close(); s.ok()) {
        ++videos_;
        if (!index_.empty()) index_.back().video = fs::path(video_->path()).filename().string();
        video_lines_.push_back(StrCat() << video_->path() << ": " << video_->frames() << " frames (" << video_->fourcc()
                                        << ")");
      } else {
        video_errors_.push_back(scene_name_ + ": " + s.message());
      }
    }
    video_.reset();
    video_failed_ = false;
  }

  const VisualizeArgs& args_;
  const nuscenes::Database& db_;
  int written_ = 0, videos_ = 0, without_gt_ = 0;
  std::vector<Skipped> skipped_;
  std::vector<std::string> video_errors_, video_lines_, gt_problems_;
  std::unique_ptr<visualize::SceneVideo> video_;
  bool video_failed_ = false;
  std::string scene_name_;
  std::vector<visualize::IndexScene> index_;
};

}  // namespace

int VisualizeMain(const VisualizeArgs& args) {
  if (const std::string problem = ArgumentProblem(args); !problem.empty()) {
    std::cerr << "tbp visualize: " << problem << "\n";
    return 2;
  }
  auto db = nuscenes::Database::Load(args.dataroot, args.version);
  if (!db.ok()) {
    std::cerr << "tbp visualize: " << db.status().message() << "\n";
    return 2;
  }
  auto splits = nuscenes::Splits::Load(args.dataroot, args.version);
  if (!splits.ok()) {
    std::cerr << "tbp visualize: " << splits.status().message() << "\n";
    return 2;
  }
  auto scenes = nuscenes::SplitSceneRows(**db, *splits, args.split);
  if (!scenes.ok()) {
    std::cerr << "tbp visualize: " << scenes.status().message() << "\n";
    return 2;
  }
  std::error_code ec;
  fs::create_directories(args.out, ec);
  if (ec) {
    std::cerr << "tbp visualize: cannot create " << args.out << ": " << ec.message() << "\n";
    return 2;
  }

  int without_pred = 0;
  const std::vector<Item> items = WorkList(**db, *scenes, args.pred, &without_pred);
  Progress progress("tbp visualize " + args.split);
  progress.Start(args.max_samples > 0 ? std::min<int64_t>(items.size(), args.max_samples) : items.size());
  PictureRun run(args, **db);
  run.Draw(items, progress);
  progress.Finish();
  if (!run.WriteIndex()) return 1;
  return run.Report(without_pred);
}

void AddVisualizeCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("visualize", "Draw cameras, ground truth and prediction per sample (PNG, MP4)");
  static VisualizeArgs args;
  cmd->add_option("--dataroot", args.dataroot, "nuScenes root folder")->required();
  cmd->add_option("--version", args.version, "Version folder, e.g. v1.0-mini")->capture_default_str();
  cmd->add_option("--split", args.split, "Split: mini_train, mini_val, train, val or a splits.json name")->required();
  cmd->add_option("--pred", args.pred, "Predictions: <token>/instance.npy (+ hdmap.npy, flow.npy)")->required();
  cmd->add_option("--gt", args.gt, "Labels of `tbp labels` (optional)");
  cmd->add_option("--out", args.out, "Output folder")->required();
  cmd->add_option("--max-samples", args.max_samples, "Stop after this many pictures (0 = all)")->capture_default_str();
  cmd->add_flag("--flow-arrows", args.flow_arrows, "Draw flow arrows on instance centres");
  cmd->add_flag("--video", args.video, "Also write one video per scene");
  cmd->add_option("--cell-pixels", args.cell_pixels, "Pixels per BEV cell (0 = about 400 per panel)")
      ->capture_default_str();
  cmd->add_option("--resolution", args.resolution, "BEV cell size in metres (sizes the ego box)")
      ->capture_default_str();
  cmd->add_option("--fps", args.fps, "Video frame rate")->capture_default_str();
  cmd->callback([exit_code] { *exit_code = VisualizeMain(args); });
}

}  // namespace tbp::app
