// Per-packet cost of the engine: a 5-node pass-through graph (source -> 3 pass-through
// nodes -> sink) carrying a 4 KB and a 400 MB tensor. Packets share tensors, so both costs
// must be about equal (target: within 2x); the small one is the per-packet overhead.
//
//   build/bin/tbp_bench_graph                  # prints both, the ratio, PASS/FAIL
//   build/bin/tbp_bench_graph --benchmark_filter=4KB
#include <benchmark/benchmark.h>

#include <ATen/ATen.h>

#include <cstdio>
#include <iostream>
#include <map>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/registry.h"
#include "stages/demo/demo_registration.h"
#include "stages/stages.h"

namespace tbp::bench {
namespace {

at::Tensor& Payload() {
  static at::Tensor t;
  return t;
}

// Emits `kPackets` packets that all hold the same preallocated tensor.
class ConstTensorSource final : public Node {
 public:
  static constexpr int kPackets = 2000;
  static NodeContract Contract() { return NodeContract().Output("OUT", kTensorsType).Serial(); }
  Status Process(ProcessContext& ctx) override {
    if (emitted_ == kPackets) return StopStatus();
    ctx.mutable_meta().set_sample_token("p" + std::to_string(emitted_++));
    Packet p = ctx.NewPacket();
    p.Add("payload", Payload());
    return ctx.Emit("OUT", std::move(p));
  }

 private:
  int emitted_ = 0;
};
TBP_REGISTER_NODE(ConstTensorSource);

constexpr const char* kGraph = R"pb(
  executor { max_in_flight: 8 }
  node { name: "source" type: "ConstTensorSource" output_stream: "OUT:a" }
  node { name: "p1" type: "FaultInjectNode" input_stream: "IN:a" output_stream: "OUT:b" }
  node { name: "p2" type: "FaultInjectNode" input_stream: "IN:b" output_stream: "OUT:c" }
  node { name: "p3" type: "FaultInjectNode" input_stream: "IN:c" output_stream: "OUT:d" }
  node { name: "sink" type: "DiscardNode" input_stream: "IN:d" }
)pb";

std::map<std::string, double> us_per_packet;

void BM_PassThrough(benchmark::State& state, int64_t bytes, const char* label) {
  Payload() = at::zeros({bytes / 4}, at::kFloat);  // allocated once, outside the timing
  auto config = ParseGraphText(kGraph, "bench");
  auto graph = BuildGraph(*config);
  if (!graph.ok()) {
    state.SkipWithError(graph.status().message().c_str());
    return;
  }
  double total_us = 0;
  int64_t runs = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    RunResult r = RunGraph(*graph, RunParams{});
    const auto end = std::chrono::steady_clock::now();
    if (!r.status.ok() || r.failed_count() > 0) state.SkipWithError("run failed");
    total_us += std::chrono::duration<double, std::micro>(end - start).count();
    ++runs;
  }
  const double per_packet = total_us / runs / ConstTensorSource::kPackets;
  state.counters["us_per_packet"] = per_packet;
  state.SetItemsProcessed(state.iterations() * ConstTensorSource::kPackets);
  us_per_packet[label] = per_packet;
  Payload() = at::Tensor();
}

BENCHMARK_CAPTURE(BM_PassThrough, 4KB, 4 << 10, "4KB")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_PassThrough, 400MB, 400 << 20, "400MB")->Unit(benchmark::kMillisecond)->MinTime(1.0);

}  // namespace
}  // namespace tbp::bench

int main(int argc, char** argv) {
  tbp::stages::LinkBuiltinStages();
  if (tbp::Status s = tbp::stages::RegisterDemoNodesOnce("libtbp_demo_nodes (linked)"); !s.ok()) {
    std::cerr << s.ToString() << "\n";
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  auto& m = tbp::bench::us_per_packet;
  if (m.count("4KB") && m.count("400MB")) {
    const double ratio = m["400MB"] / m["4KB"];
    std::printf(
        "\nper-packet cost, 5-node pass-through graph: 4 KB %.2f us, 400 MB %.2f us; "
        "ratio %.2f (target < 2: %s)\n",
        m["4KB"], m["400MB"], ratio, ratio < 2.0 ? "PASS" : "FAIL");
    return ratio < 2.0 ? 0 : 1;
  }
  return 0;
}
