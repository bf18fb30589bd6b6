// `tbp check --dataroot D --version V`: validates a nuScenes root with the project's own
// format checker (data/nuscenes/checker.h), which stands in for the devkit's load-time
// checks. Prints every problem as "<table> <token> <field>: <message>", one per line, then
// a count and what was checked (scenes, samples, key-frame and sweep sample_data,
// annotations). With --images it also decodes every camera image, sweeps included, in
// parallel with a progress line (hours on trainval, so off by default). Exit codes: 0 clean;
// 1 problems found (a missing version folder included); 2 bad command line or a --dataroot
// that is not a directory.
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/tbp/progress.h"
#include "core/status.h"
#include "data/nuscenes/checker.h"

namespace tbp::app {

void AddCheckCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("check", "Validate a nuScenes root (tables, links, files, poses)");
  static std::string dataroot;
  static std::string version = "v1.0-mini";
  cmd->add_option("--dataroot", dataroot, "Dataset root (holds <version>/, samples/, maps/)")->required();
  cmd->add_option("--version", version, "Version folder, e.g. v1.0-mini or v1.0-trainval")->capture_default_str();
  static bool images = false;
  static int threads = 0;
  cmd->add_flag("--images", images, "Also decode every camera image, as a run would read it (slow)");
  cmd->add_option("--threads", threads, "Threads decoding images (0 = all cores)")->capture_default_str();
  cmd->callback([exit_code] {
    std::error_code ec;
    if (!std::filesystem::is_directory(dataroot, ec)) {
      std::cerr << "tbp check: --dataroot " << dataroot << ": no such directory\n";
      *exit_code = 2;
      return;
    }
    Progress progress("tbp check --images", "images");
    nuscenes::ImageCheckOptions options;
    options.images = images;
    options.threads = threads;
    options.on_images = [&](int64_t count) { progress.Start(count); };
    options.on_image = [&](bool failed) { progress.Tick(failed); };
    nuscenes::CheckSummary summary;
    const auto problems = nuscenes::CheckDataset(dataroot, version, options, &summary);
    if (images) progress.Finish();
    for (const auto& p : problems) std::cout << p.ToString() << "\n";
    const std::string checked = StrCat() << " (" << summary.scenes << " scenes, " << summary.samples << " samples, "
                                         << summary.key_frames << " key-frame and " << summary.sweeps
                                         << " sweep sample_data, " << summary.annotations << " annotations)";
    if (problems.empty()) {
      std::cout << "tbp check: " << dataroot << "/" << version << ": no problems" << checked << "\n";
      *exit_code = 0;
    } else {
      std::cerr << "tbp check: " << dataroot << "/" << version << ": " << problems.size() << " problem(s)" << checked
                << "\n";
      *exit_code = 1;
    }
  });
}

}  // namespace tbp::app
