// The paper graph through `tbp run --profile`, on the CPU or a GPU (bench/paper/graph_run.h).
#include "bench/paper/graph_run.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

namespace tbp::bench {
namespace {

namespace fs = std::filesystem;

// The paper's Table 1: TBP-Former at 2.44 frames per second on one A100.
constexpr double kPaperA100SamplesPerSecond = 2.44;

fs::path TbpExecutable() { return fs::canonical("/proc/self/exe").parent_path() / "tbp"; }

bool GenerateWorld(const GraphRun& run, const fs::path& world, const fs::path& out) {
  std::error_code ec;
  fs::remove_all(world, ec);
  fs::remove_all(out, ec);
  StatusOr<ChildResult> generated =
      RunChild(TbpExecutable().string(),
               {"generate", "--out", world.string(), "--scenes", "1", "--samples-per-scene",
                std::to_string(run.samples), "--image-size", "1600x900", "--seed", "1"},
               (fs::path(run.work) / "generate.log").string());
  if (!generated.ok() || generated->exit_code != 0) {
    std::cerr << "tbp_bench_paper: tbp generate failed (" << run.work << "/generate.log)\n";
    return false;
  }
  return true;
}

}  // namespace

double LatencyNumber(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) return 0;
  const nlohmann::json& v = j[key];
  return v.is_string() ? std::stod(v.get<std::string>()) : v.get<double>();
}

std::string Fixed(double v, int digits) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

bool RunPaperGraph(const GraphRun& run, ChildResult* result, nlohmann::json* latency) {
  const fs::path world = fs::path(run.work) / "world", out = fs::path(run.work) / "run";
  if (!GenerateWorld(run, world, out)) return false;
  std::cout << "\n2. the graph: tbp run --graph " << run.graph << " --profile --device " << run.device
            << " --precision " << run.precision << " (log: " << run.work << "/run.log)\n";
  StatusOr<ChildResult> ran =
      RunChild(TbpExecutable().string(),
               {"run", "--graph", run.graph, "--dataroot", world.string(), "--version", "v1.0-mini", "--split", "train",
                "--out", out.string(), "--profile", "--set", "executor.num_threads=" + std::to_string(run.threads),
                "--device", run.device, "--precision", run.precision},
               (fs::path(run.work) / "run.log").string());
  if (!ran.ok() || ran->exit_code != 0) {
    std::cerr << "tbp_bench_paper: tbp run failed (exit " << (ran.ok() ? ran->exit_code : -1) << ", " << run.work
              << "/run.log)\n";
    return false;
  }
  *result = *ran;
  try {
    std::ifstream(out / "latency.json") >> *latency;
  } catch (const std::exception& e) {
    std::cerr << "tbp_bench_paper: " << (out / "latency.json").string() << ": " << e.what() << "\n";
    return false;
  }
  return true;
}

int RunPaperGraphOnDevice(const GraphRun& run) {
  std::cout << "tbp_bench_paper: the paper-size TBP-Former on " << run.device << " in " << run.precision << ", "
            << run.samples << " samples of 1600x900 images\n"
            << "   (steps 1 and 3-5 time this CPU's matmuls and fused kernels: not run for a device)\n";
  fs::create_directories(run.work);
  ChildResult ran;
  nlohmann::json latency;
  if (!RunPaperGraph(run, &ran, &latency)) return 2;
  std::printf("   %-16s %6s %12s\n", "stage", "calls", "ms per call");
  for (const auto& node : latency["node"]) {
    std::printf("   %-16s %6.0f %12.1f\n", node.value("name", "").c_str(), LatencyNumber(node["service"], "count"),
                LatencyNumber(node["service"], "mean_us") / 1e3);
  }
  const double wall_s = LatencyNumber(latency, "wall_us") / 1e6;
  const double done = LatencyNumber(latency, "samples_done");
  const double per_second = wall_s > 0 ? done / wall_s : 0;
  std::cout << "   end to end: " << done << " samples in " << Fixed(wall_s, 1) << " s: " << Fixed(per_second, 2)
            << " samples per second (the paper: " << Fixed(kPaperA100SamplesPerSecond, 2) << " on one A100)\n"
            << "   peak GPU memory " << Fixed(LatencyNumber(latency, "peak_device_memory_bytes") / 1e9, 2)
            << " GB (LibTorch's allocator, tensors only); peak RSS " << Fixed(ran.peak_rss_kb / 1024.0 / 1024.0, 2)
            << " GB\n";
  return 0;
}

}  // namespace tbp::bench
