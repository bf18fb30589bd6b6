// Load time and peak memory of the nuScenes reader on a generated root of >= 100 scenes,
// extrapolated to v1.0-trainval's metadata (about 1.2 GB of JSON).
//
//   build/bin/tbp_bench_nuscenes_load [--scenes 100] [--samples 40] [--root DIR]
// Generates the root once (small images: only the tables matter here), then loads it in a
// fresh process state and reports seconds, peak RSS growth, JSON bytes and the linear
// extrapolation to trainval (time and memory scale with the number of records).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "data/nuscenes/database.h"
#include "data/synthetic/generator.h"

namespace fs = std::filesystem;

namespace {

// A field of /proc/self/status in kB: VmHWM (peak resident) or VmRSS (resident now).
long StatusKb(const char* field) {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind(field, 0) == 0) return std::stol(line.substr(std::strlen(field)));
  }
  return -1;
}

uintmax_t JsonBytes(const fs::path& dir) {
  uintmax_t total = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ".json") total += e.file_size();
  }
  return total;
}

}  // namespace

int main(int argc, char** argv) {
  int scenes = 100, samples = 40;
  std::string root = (fs::temp_directory_path() / "tbp_bench_nuscenes").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--scenes"))
      scenes = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--samples"))
      samples = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--root"))
      root = argv[i + 1];
  }
  const fs::path tables = fs::path(root) / "v1.0-mini";
  if (!fs::exists(tables / "sample_data.json")) {
    tbp::synthetic::GeneratorOptions o;
    o.out_dir = root;
    o.num_scenes = scenes;
    o.samples_per_scene = samples;
    o.image_width = 32;
    o.image_height = 18;
    o.seed = 1;
    std::printf("generating %d scenes x %d samples into %s ...\n", scenes, samples, root.c_str());
    auto s = tbp::synthetic::GenerateDataset(o);
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.status().ToString().c_str());
      return 1;
    }
    // Measure the load in a fresh process, whose peak memory is the reader's alone.
    std::fflush(stdout);
    execv("/proc/self/exe", argv);
    std::perror("execv");
    return 1;
  }
  const long rss_before = StatusKb("VmHWM:");
  const auto start = std::chrono::steady_clock::now();
  auto db = tbp::nuscenes::Database::Load(root, "v1.0-mini");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!db.ok()) {
    std::fprintf(stderr, "%s\n", db.status().ToString().c_str());
    return 1;
  }
  const long rss_growth_kb = StatusKb("VmHWM:") - rss_before;
  const long resident_kb = StatusKb("VmRSS:");
  const double bytes = static_cast<double>(JsonBytes(tables));
  const double trainval_bytes = 1.2e9;
  const double factor = trainval_bytes / bytes;
  std::printf("loaded %zu scenes, %zu samples, %zu sample_data, %zu annotations\n", (*db)->scene_count(),
              (*db)->sample_count(), (*db)->tables().sample_data.size(), (*db)->tables().sample_annotation.size());
  std::printf("JSON %.1f MB in %.2f s (%.1f MB/s), peak RSS +%.1f MB (%.2f bytes of memory per JSON byte)\n",
              bytes / 1e6, seconds, bytes / 1e6 / seconds, rss_growth_kb / 1024.0, rss_growth_kb * 1024.0 / bytes);
  std::printf("resident after the load (tables kept): %.1f MB\n", resident_kb / 1024.0);
  std::printf("extrapolated to v1.0-trainval (~1.2 GB JSON, x%.1f): %.0f s, peak RSS ~%.1f GB\n", factor,
              seconds * factor, rss_growth_kb * 1024.0 * factor / 1e9);
  return 0;
}
