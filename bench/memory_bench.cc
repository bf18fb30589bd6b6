// tbp_bench_memory (`tbp bench --only memory`): memory stays flat over a long run. The tiny
// TBP-Former graph (configs/tbp_former_tiny.pbtxt, seeded weights, its own executor settings)
// runs over 1000 samples of a generated world in this process, and the resident set size is read
// every 100 samples. Target: the RSS after the last sample is at most 5% above the RSS after 200
// (the first samples fill caches: the allocator's, oneDNN's primitives, the workspaces). A leak of
// about 20 KB per sample (16 MB over the 800 samples after the 200th) misses it; less shows as a
// steady climb in the printed series.
//
// Options: --samples N (1000) --work DIR (/tmp/tbp_bench_memory) --graph G (the source tree's
// tiny graph). Exit 0 when the target is met, 1 when it is missed, 2 when the run could not start
// or a sample failed.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <vector>

#include "core/blas_threads.h"
#include "core/caching_cpu_allocator.h"
#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "data/synthetic/generator.h"
#include "stages/stages.h"

namespace tbp::bench {
namespace {

namespace fs = std::filesystem;

constexpr double kTargetGrowth = 1.05;
constexpr int64_t kEvery = 100;
constexpr int64_t kBaselineAt = 200;

double ResidentMb() {
  std::ifstream statm("/proc/self/statm");
  int64_t size = 0, resident = 0;
  statm >> size >> resident;
  return static_cast<double>(resident) * static_cast<double>(::sysconf(_SC_PAGESIZE)) / (1 << 20);
}

int Main(int64_t samples, const std::string& work, const std::string& graph_path) {
  std::cout << "tbp_bench_memory: " << graph_path << ", " << samples << " samples, RSS every " << kEvery << "\n";
  const fs::path world = fs::path(work) / "world", out = fs::path(work) / "run";
  std::error_code ec;
  fs::remove_all(world, ec);  // only what this program writes: --work may be any folder
  fs::remove_all(out, ec);
  synthetic::GeneratorOptions g;
  g.out_dir = world.string();
  g.samples_per_scene = 100;
  // Enough train scenes for `samples` (the generator makes every fifth scene a val scene).
  const int train_scenes = static_cast<int>((samples + g.samples_per_scene - 1) / g.samples_per_scene);
  g.num_scenes = train_scenes;
  while (g.num_scenes - g.num_scenes / 5 < train_scenes) ++g.num_scenes;
  g.image_width = 256;
  g.image_height = 144;
  g.seed = 3;
  auto generated = synthetic::GenerateDataset(g, [](const synthetic::SceneReport&) {});
  if (!generated.ok()) {
    std::cerr << "tbp_bench_memory: " << generated.status().message() << "\n";
    return 2;
  }
  GraphSources sources;
  sources.graph_path = graph_path;
  sources.plugin_dirs = DefaultPluginDirs();
  sources.sets = {"dataset.max_samples=" + std::to_string(samples)};
  auto config = ResolveGraph(sources);
  if (!config.ok()) {
    std::cerr << "tbp_bench_memory: " << config.status().message() << "\n";
    return 2;
  }
  auto graph = BuildGraph(*config);
  if (!graph.ok()) {
    std::cerr << "tbp_bench_memory: " << graph.status().message() << "\n";
    return 2;
  }
  RunParams params;
  params.output_dir = out.string();
  params.values = {{"dataroot", world.string()}, {"version", g.version}, {"split", "train"}};
  std::mutex mutex;
  std::vector<std::pair<int64_t, double>> rss;
  int64_t done = 0;
  RunHooks hooks;
  hooks.on_sample_done = [&](const SampleRecord&) {
    std::lock_guard<std::mutex> lock(mutex);
    if (++done % kEvery == 0) {
      rss.emplace_back(done, ResidentMb());
      std::printf("  %5lld samples: RSS %8.1f MB\n", static_cast<long long>(done), rss.back().second);
      std::fflush(stdout);
    }
  };
  const RunResult result = RunGraph(*graph, params, hooks);
  if (!result.status.ok() || result.failed_count() > 0 || static_cast<int64_t>(result.samples.size()) != samples) {
    std::cerr << "tbp_bench_memory: the run did not finish every sample (" << result.samples.size() << " of " << samples
              << ", " << result.failed_count() << " failed): " << result.status.message() << "\n";
    return 2;
  }
  double at_baseline = 0;
  for (const auto& [n, mb] : rss) {
    if (n == kBaselineAt) at_baseline = mb;
  }
  if (at_baseline <= 0 || rss.empty()) {
    std::cerr << "tbp_bench_memory: fewer than " << kBaselineAt << " samples; nothing to compare\n";
    return 2;
  }
  const double last = rss.back().second, ratio = last / at_baseline;
  const bool ok = ratio <= kTargetGrowth;
  std::printf("%s memory flat: RSS after %lld samples %.1f MB = %.1f%% of RSS after %lld (%.1f MB); target <= %.0f%%\n",
              ok ? "PASS" : "FAIL", static_cast<long long>(rss.back().first), last, 100 * ratio,
              static_cast<long long>(kBaselineAt), at_baseline, 100 * kTargetGrowth);
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace tbp::bench

int main(int argc, char** argv) {
  tbp::ApplyDefaultBlasThreads();
  tbp::InstallCachingCpuAllocator();
  tbp::stages::LinkBuiltinStages();
  int64_t samples = 1000;
  std::string work = "/tmp/tbp_bench_memory";
  std::string graph = std::string(TBP_SOURCE_DIR) + "/configs/tbp_former_tiny.pbtxt";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) {
      std::cerr << "tbp_bench_memory: " << a << " needs a value (--samples N --work DIR --graph G)\n";
      return 2;
    }
    const std::string v = argv[++i];
    if (a == "--samples") {
      samples = std::atoll(v.c_str());
    } else if (a == "--work") {
      work = v;
    } else if (a == "--graph") {
      graph = v;
    } else {
      std::cerr << "tbp_bench_memory: unknown option " << a << " (--samples N --work DIR --graph G)\n";
      return 2;
    }
  }
  if (samples < tbp::bench::kBaselineAt + tbp::bench::kEvery) {
    std::cerr << "tbp_bench_memory: --samples must be at least " << tbp::bench::kBaselineAt + tbp::bench::kEvery
              << "\n";
    return 2;
  }
  return tbp::bench::Main(samples, work, graph);
}
