// `tbp visualize --dataroot D --version V --split S --pred P [--gt G] --out DIR
//  [--max-samples N] [--flow-arrows] [--video] [--cell-pixels K] [--resolution R] [--fps F]`:
// one picture per predicted sample of the split, in scene order (stages/visualize/):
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
#include "stages/nuscenes/splits.h"
#include "stages/visualize/index_page.h"
#include "stages/visualize/sample_picture.h"
#include "stages/visualize/scene_video.h"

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
    // A missing image becomes a "missing" tile rather than a lost picture.
    images.push_back(cam.sample_data ? cv::imread(db.FilePath(*cam.sample_data), cv::IMREAD_COLOR) : cv::Mat());
  }
  return images;
}

}  // namespace

int VisualizeMain(const VisualizeArgs& args) {
  if (args.max_samples < 0 || args.cell_pixels < 0 || !(args.resolution > 0) || !(args.fps > 0)) {
    std::cerr << "tbp visualize: --max-samples and --cell-pixels must be >= 0, --resolution and --fps positive\n";
    return 2;
  }
  std::error_code ec;
  if (!fs::is_directory(args.pred, ec)) {
    std::cerr << "tbp visualize: --pred " << args.pred << " is not a folder\n";
    return 2;
  }
  if (!args.gt.empty() && !fs::is_directory(args.gt, ec)) {
    std::cerr << "tbp visualize: --gt " << args.gt << " is not a folder\n";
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
  fs::create_directories(args.out, ec);
  if (ec) {
    std::cerr << "tbp visualize: cannot create " << args.out << ": " << ec.message() << "\n";
    return 2;
  }

  // The work list first, so that the progress bar knows its length.
  struct Item {
    nuscenes::Row scene, sample;
    std::string token, pred_dir;
  };
  std::vector<Item> items;
  int without_pred = 0;
  for (nuscenes::Row scene : *scenes) {
    for (nuscenes::Row sample : (*db)->SceneSamples(scene)) {
      std::string token((*db)->Str((*db)->sample(sample).token));
      std::string pred_dir = PredictionFolder(args.pred, token);
      if (pred_dir.empty()) {
        ++without_pred;
      } else {
        items.push_back({scene, sample, std::move(token), std::move(pred_dir)});
      }
    }
  }
  Progress progress("tbp visualize " + args.split);
  progress.Start(args.max_samples > 0 ? std::min<int64_t>(items.size(), args.max_samples) : items.size());

  int written = 0, videos = 0, without_gt = 0;
  std::vector<Skipped> skipped;
  std::vector<std::string> video_errors, video_lines, gt_problems;
  std::unique_ptr<visualize::SceneVideo> video;
  bool video_failed = false;
  std::string scene_name;
  std::vector<visualize::IndexScene> index;
  // Closes the current scene's video, if any.
  auto finish_video = [&] {
    if (video && video->frames() > 0) {
      if (Status s = video->Close(); s.ok()) {
        ++videos;
        if (!index.empty()) index.back().video = fs::path(video->path()).filename().string();
        video_lines.push_back(StrCat() << video->path() << ": " << video->frames() << " frames (" << video->fourcc()
                                       << ")");
      } else {
        video_errors.push_back(scene_name + ": " + s.message());
      }
    }
    video.reset();
    video_failed = false;
  };
  for (size_t k = 0; k < items.size(); ++k) {
    if (args.max_samples > 0 && written >= args.max_samples) break;
    const Item& item = items[k];
    if (k == 0 || item.scene != items[k - 1].scene) {
      finish_video();
      scene_name = std::string((*db)->scene(item.scene).name);
      index.push_back({scene_name, "", {}});
    }
    const nuscenes::Row sample = item.sample;
    const std::string& token = item.token;
    const std::string& pred_dir = item.pred_dir;
    auto pred = visualize::ReadBevFolder(pred_dir, args.flow_arrows);
    if (!pred.ok()) {
      skipped.push_back({token, pred.status().message()});
      progress.Tick(true);
      continue;
    }
    std::optional<visualize::BevSample> gt;
    if (!args.gt.empty()) {
      auto g = visualize::ReadBevFolder((fs::path(args.gt) / token).string(), args.flow_arrows);
      if (g.ok()) {
        gt = std::move(*g);
      } else if (g.status().code() != StatusCode::kNotFound) {
        gt_problems.push_back(token + ": " + g.status().message());
      }
    }
    if (!gt) ++without_gt;

    visualize::BevRenderOptions options;
    const int64_t cells = std::max(pred->instance.size(1), pred->instance.size(2));
    options.cell_pixels = args.cell_pixels > 0 ? args.cell_pixels
                                               : std::max<int>(1, static_cast<int>(std::lround(400.0 / cells)));
    options.resolution_m = args.resolution;
    options.flow_arrows = args.flow_arrows;
    const std::string title = scene_name + "  sample " + std::to_string((*db)->PositionInScene(sample)) + "  " + token;
    cv::Mat picture;
    try {
      picture = visualize::RenderSamplePicture(ReadCameras(**db, sample), gt, *pred, title, options);
    } catch (const std::exception& e) {
      skipped.push_back({token, e.what()});
      progress.Tick(true);
      continue;
    }
    const std::string png = (fs::path(args.out) / (token + ".png")).string();
    if (!cv::imwrite(png, picture)) {
      skipped.push_back({token, "cannot write " + png});
      progress.Tick(true);
      continue;
    }
    ++written;
    index.back().pictures.push_back(token + ".png");
    progress.Tick(false);
    if (args.video && !video_failed) {
      if (!video) {
        video = std::make_unique<visualize::SceneVideo>();
        if (Status s = video->Open((fs::path(args.out) / (scene_name + ".mp4")).string(), args.fps, picture.size());
            !s.ok()) {
          video_errors.push_back(scene_name + ": " + s.message());
          video.reset();
          video_failed = true;
          continue;
        }
      }
      if (Status s = video->Add(picture); !s.ok()) video_errors.push_back(scene_name + ": " + s.message());
    }
  }
  finish_video();
  progress.Finish();
  index.erase(std::remove_if(index.begin(), index.end(), [](const visualize::IndexScene& scene) { return scene.pictures.empty(); }),
              index.end());
  if (written > 0) {
    if (Status s = visualize::WriteIndexPage(args.out, "tbp visualize: " + args.split, index); !s.ok()) {
      std::cerr << "tbp visualize: " << s.message() << "\n";
      return 1;
    }
  }

  std::cout << "tbp visualize: " << written << " pictures written into " << args.out;
  if (args.video) std::cout << ", " << videos << (videos == 1 ? " video" : " videos");
  std::cout << "; " << skipped.size() << " samples skipped, " << without_pred
            << " samples of the split without a prediction folder";
  if (written > 0 && without_gt > 0) std::cout << ", " << without_gt << " drawn without ground truth";
  std::cout << "\n";
  for (const Skipped& s : skipped) std::cout << "  skipped " << s.token << ": " << s.reason << "\n";
  for (const std::string& g : gt_problems) std::cout << "  ground truth unreadable, drawn without: " << g << "\n";
  for (const std::string& v : video_lines) std::cout << "  video " << v << "\n";
  for (const std::string& e : video_errors) std::cout << "  video failed " << e << "\n";
  if (written == 0) {
    std::cerr << "tbp visualize: nothing written (no sample of split " << args.split << " has a drawable folder in "
              << args.pred << ")\n";
    return 1;
  }
  return 0;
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
