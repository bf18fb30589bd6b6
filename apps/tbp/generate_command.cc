// `tbp generate --out D [--scenes N] [--samples-per-scene K] [--image-size WxH] [--seed S]
//  [--version v1.0-mini] [--sweeps] [--camera-delays]`: writes a synthetic nuScenes-format
// dataset (data/synthetic/generator.h), with --sweeps also the non-key frames between key frames
// (cameras at 12 Hz, LIDAR_TOP at 20 Hz), with --camera-delays each camera's key frame when the
// lidar passes it. Prints one line per scene and a summary. Exit codes:
// 0 done; 2 bad command line; 1 generation failed (the message names the file).
#include <iomanip>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "data/synthetic/generator.h"

// AddGenerateCommand is declared in apps/tbp/commands.h, which is not included: that header
// reaches LibTorch, and this file also builds into a torch-free stand-in for tests
// (tests/synthetic/CMakeLists.txt), as check_command.cc does.

namespace tbp::app {
namespace {

struct GenerateArgs {
  synthetic::GeneratorOptions options;
  std::string image_size = "1600x900";
};

int GenerateMain(GenerateArgs& args) {
  if (Status s = synthetic::ParseImageSize(args.image_size, "--image-size", &args.options.image_width,
                                           &args.options.image_height);
      !s.ok()) {
    std::cerr << "tbp generate: " << s.message() << "\n";
    return 2;
  }
  if (Status s = synthetic::ValidateOptions(args.options); !s.ok()) {
    std::cerr << "tbp generate: " << s.message() << "\n";
    return 2;
  }
  const auto& o = args.options;
  std::cout << "tbp generate: " << o.num_scenes << " scenes x " << o.samples_per_scene << " samples, " << o.image_width
            << "x" << o.image_height << (o.sweeps ? ", with sweeps" : "") << ", seed " << o.seed << ", into "
            << o.out_dir << "/" << o.version << std::endl;
  auto on_scene = [](const synthetic::SceneReport& r) {
    std::cout << "  scene " << (r.index + 1) << "/" << r.total << " " << r.name << " (" << r.location
              << "): " << r.samples << " samples, " << r.instances << " instances, " << r.annotations
              << " annotations, " << (r.sweeps > 0 ? std::to_string(r.sweeps) + " sweeps, " : "") << std::fixed
              << std::setprecision(2) << r.seconds << " s" << std::endl;
  };
  auto summary = synthetic::GenerateDataset(o, on_scene);
  if (!summary.ok()) {
    std::cerr << "tbp generate: " << summary.status().message() << "\n";
    return 1;
  }
  std::cout << "tbp generate: done: " << summary->scenes << " scenes, " << summary->samples << " samples, "
            << summary->annotations << " annotations (" << summary->instances << " instances), " << summary->images
            << " images" << (o.sweeps ? ", " + std::to_string(summary->sweeps) + " sweeps" : "") << " in " << std::fixed
            << std::setprecision(2) << summary->seconds << " s" << std::endl;
  return 0;
}

}  // namespace

void AddGenerateCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("generate", "Write a synthetic nuScenes-format dataset");
  static GenerateArgs args;
  cmd->add_option("--out", args.options.out_dir, "Output dataroot")->required();
  cmd->add_option("--scenes", args.options.num_scenes, "Number of scenes")->capture_default_str();
  cmd->add_option("--samples-per-scene", args.options.samples_per_scene, "Keyframes (2 Hz) per scene")
      ->capture_default_str();
  cmd->add_option("--image-size", args.image_size, "Camera image size WIDTHxHEIGHT")->capture_default_str();
  cmd->add_option("--seed", args.options.seed, "Random seed (same seed => identical files)")->capture_default_str();
  cmd->add_option("--version", args.options.version, "Version folder (table root)")->capture_default_str();
  cmd->add_flag("--sweeps", args.options.sweeps,
                "Also write sweeps: camera (12 Hz) and LIDAR_TOP (20 Hz) frames between the key frames");
  cmd->add_flag("--camera-delays", args.options.camera_delays,
                "Take each camera's key frame when the lidar passes it, 0 to 42 ms after the sample, as nuScenes "
                "does");
  cmd->callback([exit_code] { *exit_code = GenerateMain(args); });
}

}  // namespace tbp::app
