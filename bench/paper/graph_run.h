// The paper graph run end to end by `tbp run --profile` in a child process over a generated
// world of 1600x900 images (step 2 of tbp_bench_paper), and the same run on a GPU, which is all
// the paper benchmark measures there (its other steps time this CPU's kernels).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "bench/paper/child_process.h"

namespace tbp::bench {

struct GraphRun {
  int samples = 6;
  std::string work;   // the world, the run folder and the logs go here
  std::string graph;  // the graph config
  int threads = 1;    // executor.num_threads
  std::string device = "cpu";
  std::string precision = "fp32";
};

// A number of latency.json (the profile proto as JSON: 64-bit integers are strings there); 0
// when absent.
double LatencyNumber(const nlohmann::json& j, const char* key);
std::string Fixed(double v, int digits);

// Generates the world (the last run's removed first), runs the graph over it and reads its
// latency.json; false (after saying why, with the log's path) when any of that fails.
bool RunPaperGraph(const GraphRun& run, ChildResult* result, nlohmann::json* latency);

// tbp_bench_paper --device D: the graph on D, reported per stage (ms per call) and end to end
// (seconds per sample, samples per second, peak GPU memory, peak host memory), with the paper's
// own A100 figure beside it. Numbers only: 0 when the run worked, 2 when it did not.
int RunPaperGraphOnDevice(const GraphRun& run);

}  // namespace tbp::bench
