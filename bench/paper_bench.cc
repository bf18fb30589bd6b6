// tbp_bench_paper (`tbp bench --only paper`): the paper-size TBP-Former on this machine, in one
// run, so that every ratio compares numbers measured side by side.
//
//   1. The machine: matrix-multiply GFLOP/s at the shapes of PoseSync's linears (the system
//      BLAS and oneDNN, whole and in chunks; the best per shape), convolution GFLOP/s at the
//      model's convolution shapes.
//   2. The paper graph (configs/tbp_former_paper.pbtxt, its own executor settings) over a
//      generated world of 1600x900 images, through `tbp run --profile` in a child process:
//      per stage the time per call, the counted GMAC per call (3.), the achieved GFLOP/s and its
//      fraction of the machine's matmul rate; end-to-end seconds per sample, samples per hour
//      and the run's peak resident memory.
//   3. The model parts at full size, seeded as the graph seeds them: MACs counted on the
//      modules' own forward, and each fused inference path against that forward (max abs diff).
//   4. Multi-scale deformable attention at the paper's inference size (one camera's hit
//      queries): the fused kernel against the grid_sample reference, forward, inference mode.
//   5. The C++ ResNet-101 + FPN against torchvision's eager ResNet-101 (/usr/bin/python3, when
//      it has torchvision) on the same 6 x 3 x 224 x 480 input.
// Targets: end-to-end <= 16 s per sample; PoseSync >= 50% of the best matmul rate (its counted
// FLOP over its time per frame in the graph, at the thread count the rate was measured with);
// peak RSS <= 3 GB; deformable attention >= 10x; backbone >= 1.3x; fused paths equal to their
// modules within 1e-3 of the output's scale. Exit 0 when all are met, 1 when one is missed, 2 when
// the benchmark could not run.
//
// Options: --samples N (6, at least 6) --work DIR (/tmp/tbp_bench_paper) --graph G (the source tree's paper
// graph) --threads T (the machine's cores) --device D and --precision P (cpu and fp32: another
// runs step 2 only, on that device, bench/paper/graph_run.h).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "bench/paper/child_process.h"
#include "bench/paper/graph_run.h"
#include "bench/paper/machine_rates.h"
#include "bench/paper/part_checks.h"
#include "core/blas_threads.h"
#include "core/caching_cpu_allocator.h"
#include "core/graph_config.h"
#include "core/node_lookup.h"
#include "model/attention/deformable_attention.h"
#include "proto/model_options.pb.h"
#include "stages/posesync/posesync_options.pb.h"

namespace tbp::bench {
namespace {

namespace fs = std::filesystem;

struct Args {
  int samples = 6;
  std::string work = "/tmp/tbp_bench_paper";
  std::string graph = std::string(TBP_SOURCE_DIR) + "/configs/tbp_former_paper.pbtxt";
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string device = "cpu";
  std::string precision = "fp32";

  GraphRun Run() const { return GraphRun{samples, work, graph, threads, device, precision}; }
};

constexpr double kTargetSecondsPerSample = 16.0;
constexpr double kTargetPoseSyncFraction = 0.5;
constexpr double kTargetPeakRssGb = 3.0;
constexpr double kTargetDeformRatio = 10.0;
constexpr double kTargetBackboneRatio = 1.3;
constexpr double kTargetRelativeDiff = 1e-3;

const char* const kWho = "the paper benchmark";

struct Verdicts {
  int missed = 0;
  void Check(bool ok, const std::string& line) {
    std::cout << (ok ? "PASS " : "FAIL ") << line << "\n";
    if (!ok) ++missed;
  }
};

// PoseSync's linears at one frame: rows are the BEV queries, except the cross-attention's
// value projection, whose rows are the cameras' feature tokens.
std::vector<MatmulShape> PoseSyncShapes(const PoseSyncOptions& o, int64_t tokens) {
  const int64_t q = static_cast<int64_t>(std::llround((o.grid().x_max() - o.grid().x_min()) / o.grid().resolution()) *
                                         std::llround((o.grid().y_max() - o.grid().y_min()) / o.grid().resolution()));
  const int64_t c = o.embed_dims(), hh = o.heads(), lp = o.levels() * o.points(), sp = o.self_attention_points();
  std::vector<MatmulShape> shapes;
  if (o.self_attention()) {
    shapes.push_back({"self-attn offsets", q, 2 * c, 2 * hh * sp * 2});
    shapes.push_back({"self-attn weights", q, 2 * c, 2 * hh * sp});
    shapes.push_back({"self-attn value", q, c, c});
    shapes.push_back({"self-attn output", q, c, c});
  }
  shapes.push_back({"cross-attn offsets", q, c, hh * lp * 2});
  shapes.push_back({"cross-attn weights", q, c, hh * lp});
  shapes.push_back({"cross-attn value", tokens, c, c});
  shapes.push_back({"cross-attn output", q, c, c});
  shapes.push_back({"ffn in", q, c, o.ffn_dims()});
  shapes.push_back({"ffn out", q, o.ffn_dims(), c});
  return shapes;
}

double MedianSeconds(const std::function<void()>& fn, int runs) {
  fn();
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// One camera's hit queries at the paper's inference size.
double DeformRatio(int threads) {
  at::set_num_threads(threads);
  const model::SpatialShapes shapes = {{28, 60}, {14, 30}, {7, 15}, {4, 8}};
  int64_t nv = 0;
  for (const auto& [h, w] : shapes) nv += h * w;
  const int64_t nq = 10000, hh = 8, levels = 4, p = 8, cd = 32;
  torch::manual_seed(0);
  const at::Tensor value = torch::randn({1, nv, hh, cd});
  const at::Tensor loc = torch::rand({1, nq, hh, levels, p, 2}) * 1.2 - 0.1;
  const at::Tensor attn = torch::softmax(torch::randn({1, nq, hh, levels * p}), -1).view({1, nq, hh, levels, p});
  c10::InferenceMode inference;
  auto time = [&](model::MsDeformAttnImpl impl) {
    model::MsDeformAttnOptions o;
    o.impl = impl;
    return MedianSeconds([&] { model::MsDeformAttn(value, shapes, {}, loc, attn, o); }, 5);
  };
  const double reference = time(model::MsDeformAttnImpl::kReference), fused = time(model::MsDeformAttnImpl::kFused);
  std::cout << "deformable attention, " << nq << " queries, 4 levels 28x60..4x8, 8 heads x 32, 8 points, " << threads
            << " threads: grid_sample reference " << Fixed(reference * 1e3, 1) << " ms, fused " << Fixed(fused * 1e3, 1)
            << " ms\n";
  return reference / fused;
}

// The paper graph, resolved with its plugins, and what the steps read from it.
struct PaperGraph {
  GraphConfig config;
  PoseSyncOptions posesync;
  std::pair<int64_t, int64_t> image;  // the decode node's (height, width)
};

// What the targets judge, as the steps measure it.
struct Measured {
  double matmul_rate = 0;      // GFLOP/s: the best at PoseSync's shapes, FLOP-weighted
  double posesync_gflops = 0;  // PoseSync's counted FLOP over its time per frame in the graph
  double per_sample = 0;       // end-to-end seconds per sample
  double peak_gb = 0;          // the tbp run's peak resident memory
  double deform_ratio = 0;     // fused deformable attention over the grid_sample reference
  double torchvision_s = 0;    // torchvision's ResNet-101; 0 when not measured
  double cpp_backbone_s = 0;   // the C++ ResNet-101 + FPN
};

// The graph and its PoseSync and decode options; false (after saying why) when it cannot be read.
bool LoadPaperGraph(const Args& args, PaperGraph* graph) {
  GraphSources sources;
  sources.graph_path = args.graph;
  sources.plugin_dirs = DefaultPluginDirs();
  StatusOr<GraphConfig> config = ResolveGraph(sources);
  if (!config.ok()) {
    std::cerr << "tbp_bench_paper: " << config.status().message() << "\n";
    return false;
  }
  StatusOr<PoseSyncOptions> posesync = OptionsOfTheNodeOfType<PoseSyncOptions>(*config, "PoseSyncNode", kWho);
  if (!posesync.ok()) {
    std::cerr << "tbp_bench_paper: " << args.graph << ": " << posesync.status().message() << "\n";
    return false;
  }
  StatusOr<std::pair<int64_t, int64_t>> image = DecodeImageSize(*config);
  if (!image.ok()) {
    std::cerr << "tbp_bench_paper: " << image.status().message() << "\n";
    return false;
  }
  graph->config = std::move(*config);
  graph->posesync = std::move(*posesync);
  graph->image = *image;
  return true;
}

// 1. The machine's matmul rates at PoseSync's linear shapes, as a table; returns the best rate.
double MeasureMatmulRate(const Args& args, const PaperGraph& graph) {
  const PoseSyncOptions& posesync = graph.posesync;
  int64_t tokens = 0;
  for (const auto& [h, w] : BackboneLevelSizes(graph.image.first, graph.image.second, posesync.levels())) {
    tokens += posesync.cameras() * h * w;
  }
  std::cout << "1. machine: matmul GFLOP/s at PoseSync's linear shapes, " << args.threads << " threads\n";
  std::printf("   %-20s %7s %5s %5s %13s %15s %12s %14s\n", "linear", "rows", "in", "out", "BLAS whole", "BLAS chunks",
              "oneDNN whole", "oneDNN chunks");
  const std::vector<MatmulRate> rates =
      MeasureMatmuls(PoseSyncShapes(posesync, tokens), args.threads, posesync.inference_chunk());
  for (const MatmulRate& r : rates) {
    std::printf("   %-20s %7lld %5lld %5lld %13.1f %15.1f %12.1f %14.1f\n", r.shape.name.c_str(),
                static_cast<long long>(r.shape.rows), static_cast<long long>(r.shape.in),
                static_cast<long long>(r.shape.out), r.blas_whole, r.blas_chunks, r.onednn_whole, r.onednn_chunks);
  }
  const double matmul_rate = WeightedBest(rates);
  std::cout << "   best matmul rate at PoseSync's shapes (FLOP-weighted): " << Fixed(matmul_rate, 1) << " GFLOP/s\n";
  return matmul_rate;
}

// 1. The machine's convolution rates at the model's convolution shapes.
void MeasureConvRates(const Args& args) {
  std::cout << "   convolution GFLOP/s (LibTorch -> oneDNN):\n";
  const std::vector<ConvShape> convs = {
      {"ResNet-101 3x3 256->256, 14x30, 6 images", 6, 256, 14, 30, 256, 3, 1},
      {"ResNet-101 1x1 1024->256, 14x30, 6 images", 6, 1024, 14, 30, 256, 1, 1},
      {"STPT stem 3x3 768->64, 200x200", 1, 768, 200, 200, 64, 3, 1},
      {"heads 3x3 64->64, 200x200, 5 states", 5, 64, 200, 200, 64, 3, 1},
  };
  for (const ConvShape& c : convs) {
    std::cout << "   " << c.name << ": " << Fixed(MeasureConv(c, args.threads), 1) << "\n";
  }
}

// 3. The model parts at full size, each fused path judged against its module's forward.
StatusOr<std::vector<PartCheck>> CheckModelParts(const GraphConfig& config, Verdicts* verdicts) {
  std::cout << "\n3. model parts at full size (fused inference path against the module's forward)\n";
  TBP_ASSIGN_OR_RETURN(std::vector<PartCheck> checks, CheckParts(config));
  for (const PartCheck& c : checks) {
    std::cout << "   " << c.node << " (" << c.call << "): " << Fixed(c.gmac, 1) << " GMAC counted; module "
              << Fixed(c.reference_s, 2) << " s";
    if (c.fused_s > 0) {
      std::cout << ", fused " << Fixed(c.fused_s, 2) << " s, max abs diff " << c.max_abs_diff << " at scale "
                << Fixed(c.max_abs, 2) << "\n";
      verdicts->Check(c.max_abs_diff <= kTargetRelativeDiff * std::max(1.0, c.max_abs),
                      c.node + " fused path equals the module: max abs diff " + std::to_string(c.max_abs_diff) +
                          " (target <= " + std::to_string(kTargetRelativeDiff) + " x scale)");
    } else {
      std::cout << "\n";
    }
  }
  return checks;
}

// The graph run's stage table (per call, with the counted GMAC of the parts checked) and its end
// to end line; fills measured's posesync_gflops, per_sample and peak_gb.
void ReportStages(const nlohmann::json& latency, const ChildResult& ran, const std::vector<PartCheck>& checks,
                  Measured* measured) {
  const double wall_s = LatencyNumber(latency, "wall_us") / 1e6;
  const int64_t done = static_cast<int64_t>(LatencyNumber(latency, "samples_done"));
  std::cout << "\n   per stage (the graph's run):\n";
  std::printf("   %-16s %6s %12s %10s %10s %12s\n", "stage", "calls", "ms per call", "GMAC", "GFLOP/s", "of matmul");
  for (const auto& node : latency["node"]) {
    const std::string name = node.value("name", "");
    const double count = LatencyNumber(node["service"], "count");
    const double mean_ms = LatencyNumber(node["service"], "mean_us") / 1e3;
    const auto check = std::find_if(checks.begin(), checks.end(), [&](const PartCheck& c) { return c.node == name; });
    if (check == checks.end()) {
      std::printf("   %-16s %6.0f %12.1f\n", name.c_str(), count, mean_ms);
      continue;
    }
    const double gflops = mean_ms > 0 ? 2 * check->gmac / (mean_ms / 1e3) : 0;
    if (name == "posesync") measured->posesync_gflops = gflops;
    std::printf("   %-16s %6.0f %12.1f %10.1f %10.1f %11.0f%%\n", name.c_str(), count, mean_ms, check->gmac, gflops,
                100 * gflops / measured->matmul_rate);
  }
  const double per_sample = done > 0 ? wall_s / done : 0;
  const double peak_gb = ran.peak_rss_kb / 1024.0 / 1024.0;
  std::cout << "   end to end: " << done << " samples in " << Fixed(wall_s, 1) << " s: " << Fixed(per_sample, 2)
            << " s per sample, " << Fixed(per_sample > 0 ? 3600 / per_sample : 0, 0) << " samples per hour; peak RSS "
            << Fixed(peak_gb, 2) << " GB (the whole tbp run process, " << Fixed(ran.wall_s, 1) << " s with start-up)\n";
  measured->per_sample = per_sample;
  measured->peak_gb = peak_gb;
}

// 5. torchvision's eager ResNet-101 through /usr/bin/python3, logged to `log`: the median
// seconds its script reports, 0 when it could not run (no torchvision, say).
double TorchvisionSeconds(const Args& args, const fs::path& log) {
  const fs::path script = fs::path(TBP_SOURCE_DIR) / "scripts" / "bench_torchvision_resnet.py";
  StatusOr<ChildResult> tv =
      RunChild("/usr/bin/python3", {script.string(), "--threads", std::to_string(args.threads)}, log.string());
  double torchvision_s = 0;
  if (tv.ok() && tv->exit_code == 0) {
    try {
      std::ifstream in(log);
      std::string line, last;
      while (std::getline(in, line)) {
        if (!line.empty() && line[0] == '{') last = line;
      }
      torchvision_s = nlohmann::json::parse(last).value("median_s", 0.0);
    } catch (const std::exception&) {
      torchvision_s = 0;
    }
  }
  return torchvision_s;
}

// Every target's verdict after the ones of the parts; returns the exit code (0: all met).
int ReportVerdicts(const Measured& m, const fs::path& torchvision_log, Verdicts* verdicts) {
  verdicts->Check(
      m.per_sample > 0 && m.per_sample <= kTargetSecondsPerSample,
      "end to end " + Fixed(m.per_sample, 2) + " s per sample (target <= " + Fixed(kTargetSecondsPerSample, 0) + ")");
  verdicts->Check(m.posesync_gflops >= kTargetPoseSyncFraction * m.matmul_rate,
                  "PoseSync " + Fixed(m.posesync_gflops, 1) +
                      " GFLOP/s = " + Fixed(100 * m.posesync_gflops / m.matmul_rate, 0) + "% of the best matmul rate " +
                      Fixed(m.matmul_rate, 1) + " (target >= " + Fixed(100 * kTargetPoseSyncFraction, 0) + "%)");
  verdicts->Check(m.peak_gb <= kTargetPeakRssGb,
                  "peak RSS " + Fixed(m.peak_gb, 2) + " GB (target <= " + Fixed(kTargetPeakRssGb, 0) + ")");
  verdicts->Check(m.deform_ratio >= kTargetDeformRatio,
                  "deformable attention ratio " + Fixed(m.deform_ratio, 1) +
                      "x, fused over grid_sample (target >= " + Fixed(kTargetDeformRatio, 0) + "x)");
  if (m.torchvision_s > 0) {
    verdicts->Check(m.torchvision_s / m.cpp_backbone_s >= kTargetBackboneRatio,
                    "backbone ratio " + Fixed(m.torchvision_s / m.cpp_backbone_s, 2) +
                        "x, torchvision ResNet-101 over the C++ ResNet-101 + FPN (target >= " +
                        Fixed(kTargetBackboneRatio, 1) + "x)");
  } else {
    std::cout << "backbone ratio: not measured, /usr/bin/python3 has no torchvision (" << torchvision_log.string()
              << ")\n";
  }
  std::cout << "tbp_bench_paper: "
            << (verdicts->missed == 0 ? "every target met" : std::to_string(verdicts->missed) + " target(s) missed")
            << "\n";
  return verdicts->missed == 0 ? 0 : 1;
}

int Main(const Args& args) {
  std::cout << "tbp_bench_paper: the paper-size TBP-Former, " << args.threads << " threads, " << args.samples
            << " samples of 1600x900 images\n\n";
  fs::create_directories(args.work);
  PaperGraph graph;
  if (!LoadPaperGraph(args, &graph)) return 2;

  Measured measured;
  measured.matmul_rate = MeasureMatmulRate(args, graph);
  MeasureConvRates(args);
  SetBlasThreads(1);
  at::set_num_threads(args.threads);

  ChildResult ran;
  nlohmann::json latency;
  if (!RunPaperGraph(args.Run(), &ran, &latency)) return 2;

  Verdicts verdicts;
  StatusOr<std::vector<PartCheck>> checks = CheckModelParts(graph.config, &verdicts);
  if (!checks.ok()) {
    std::cerr << "tbp_bench_paper: " << checks.status().message() << "\n";
    return 2;
  }
  ReportStages(latency, ran, *checks, &measured);

  std::cout << "\n4. ";
  measured.deform_ratio = DeformRatio(args.threads);
  std::cout << "\n5. backbone against torchvision's eager ResNet-101 (6 x 3 x 224 x 480, " << args.threads
            << " threads)\n";
  const fs::path torchvision_log = fs::path(args.work) / "torchvision.log";
  measured.torchvision_s = TorchvisionSeconds(args, torchvision_log);
  StatusOr<double> cpp_backbone = BackboneSeconds(graph.config, 6, 5);
  if (!cpp_backbone.ok()) {
    std::cerr << "tbp_bench_paper: " << cpp_backbone.status().message() << "\n";
    return 2;
  }
  measured.cpp_backbone_s = *cpp_backbone;
  std::cout << "   C++ ResNet-101 + FPN: " << Fixed(*cpp_backbone, 3) << " s (median of 5)";
  if (measured.torchvision_s > 0) std::cout << "; torchvision ResNet-101: " << Fixed(measured.torchvision_s, 3) << " s";
  std::cout << "\n\n";
  return ReportVerdicts(measured, torchvision_log, &verdicts);
}

}  // namespace
}  // namespace tbp::bench

int main(int argc, char** argv) {
  std::cout.setf(std::ios::unitbuf);  // progress shows in the log as it happens
  tbp::ApplyDefaultBlasThreads();
  tbp::InstallCachingCpuAllocator();
  tbp::bench::Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "tbp_bench_paper: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--samples") {
      args.samples = std::atoi(value().c_str());
    } else if (a == "--work") {
      args.work = value();
    } else if (a == "--graph") {
      args.graph = value();
    } else if (a == "--threads") {
      args.threads = std::atoi(value().c_str());
    } else if (a == "--device") {
      args.device = value();
    } else if (a == "--precision") {
      args.precision = value();
    } else {
      std::cerr << "tbp_bench_paper: unknown option " << a
                << " (--samples N --work DIR --graph G --threads T --device D --precision P)\n";
      return 2;
    }
  }
  // Fewer samples would let the first one's warm-up (oneDNN building its kernels, workspaces
  // and the allocator's cache filling) weigh in the per-call means the targets judge.
  if (args.samples < 6 || args.threads < 1) {
    std::cerr << "tbp_bench_paper: --samples must be >= 6 and --threads >= 1\n";
    return 2;
  }
  try {
    if (args.device != "cpu" || args.precision != "fp32") return tbp::bench::RunPaperGraphOnDevice(args.Run());
    return tbp::bench::Main(args);
  } catch (const std::exception& e) {  // a malformed latency.json, an unwritable --work, ...
    std::cerr << "tbp_bench_paper: " << e.what() << "\n";
    return 2;
  }
}
