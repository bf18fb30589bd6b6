// The flow-graph runtime: ordering, cancellation, the in-flight limiter, determinism,
// failure accounting, fan-out/gather, joins, scene resets, and the profiler's trace.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ATen/ATen.h>

#include <unistd.h>
#include <chrono>

#include <filesystem>
#include <fstream>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/npy_tensor.h"
#include "core/run_outputs.h"
#include "tests/core/test_nodes.h"

namespace tbp::testing {
namespace {

// source -> delay (unlimited, random sleeps) -> [ordered] mean -> sink
std::string OrderedGraph(int samples, int per_scene, int max_in_flight, int max_delay_us,
                         const std::string& extra_executor = "") {
  return StrCat() << "executor { max_in_flight: " << max_in_flight << " num_threads: 4 " << extra_executor << " }\n"
                  << R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] {
)pb"
                  << "num_samples: " << samples << " samples_per_scene: " << per_scene
                  << " shape: [2, 3] seed: 3 } } }\n"
                  << R"pb(
    node { name: "delay" node: "FaultInjectNode" input_stream: "IN:raw" output_stream: "OUT:late"
      options { [type.googleapis.com/tbp.FaultInjectOptions] { )pb"
                  << "max_delay_us: " << max_delay_us << R"pb( seed: 11 } } }
    node { name: "mean" node: "RunningMeanNode" input_stream: "TENSOR:late" output_stream: "MEAN:mean" }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:mean" }
  )pb";
}

class RuntimeTest : public ::testing::Test {
 protected:
  void SetUp() override { TestLog::Get().Clear(); }
};

TEST_F(RuntimeTest, OrderedNodeSeesSourceOrderDespiteRandomDelaysUpstream) {
  RunResult r = RunText(OrderedGraph(/*samples=*/40, /*per_scene=*/10, /*in_flight=*/8,
                                     /*max_delay_us=*/3000));
  ASSERT_TRUE(r.status.ok()) << r.status;
  auto records = TestLog::Get().Records("sink");
  ASSERT_EQ(records.size(), 40u);
  // The sink is unlimited, so it may record out of order; the ordered mean is what must
  // have been fed in order: check each output equals the in-order running mean.
  std::map<int64_t, at::Tensor> by_seq;
  for (auto& rec : records) by_seq[rec.sequence] = rec.x;
  at::Tensor sum;
  for (int64_t seq = 0; seq < 40; ++seq) {
    at::Generator gen = at::detail::createCPUGenerator(3 * 7919 + seq);
    at::Tensor x = at::randn({2, 3}, gen, at::kFloat);
    if (seq % 10 == 0) sum = at::zeros_like(x);
    sum = sum + x;
    EXPECT_TRUE(at::allclose(by_seq[seq], sum / static_cast<double>(seq % 10 + 1)))
        << "sequence " << seq << " saw its samples out of order";
  }
  // (Samples 10, 20, 30 match only if Reset ran at each scene change.)
}

TEST_F(RuntimeTest, OutputsIdenticalForMaxInFlightOneAndEight) {
  auto run = [](int in_flight) {
    TestLog::Get().Clear();
    RunResult r = RunText(OrderedGraph(24, 6, in_flight, 1000));
    EXPECT_TRUE(r.status.ok()) << r.status;
    std::map<int64_t, at::Tensor> out;
    for (auto& rec : TestLog::Get().Records("sink")) out[rec.sequence] = rec.x;
    return out;
  };
  auto one = run(1);
  auto eight = run(8);
  ASSERT_EQ(one.size(), 24u);
  ASSERT_EQ(eight.size(), 24u);
  for (auto& [seq, x] : one) EXPECT_TRUE(at::equal(x, eight[seq])) << "sequence " << seq;
}

// Fan-out, gather, a join with the unsplit input, a failing sample and random delays, at every
// limiter width from 1 to 16: the same sample fails, in the same node, and the rest give the
// same values. scripts/sanitize.sh thread runs this under TSan.
TEST_F(RuntimeTest, FanOutJoinAndFailureAgreeForMaxInFlightOneToSixteen) {
  auto run = [](int in_flight) {
    TestLog::Get().Clear();
    RunResult r = RunText(StrCat() << "executor { max_in_flight: " << in_flight << " num_threads: 4 }"
                                   << R"pb(
      node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
        options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 20 samples_per_scene: 5 shape: [4, 3] seed: 5 } } }
      node { name: "split" node: "SplitNode" input_stream: "TENSOR:raw" output_stream: "PARTS:rows" }
      node { name: "delay" node: "FaultInjectNode" input_stream: "IN:rows" output_stream: "OUT:rows2"
        options { [type.googleapis.com/tbp.FaultInjectOptions] { max_delay_us: 300 seed: 2 fail_on_sequence: 7 message: "bad row" } } }
      node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:rows2" output_stream: "TENSOR:scaled"
        options { [type.googleapis.com/tbp.ScaleOptions] { factor: 2.0 } } }
      node { name: "gather" node: "GatherNode" input_stream: "PARTS:scaled" output_stream: "TENSORS:stacked" }
      node { name: "add" node: "AddNode" input_stream: "A:stacked" input_stream: "B:raw" output_stream: "SUM:sum" }
      node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:sum" }
    )pb");
    EXPECT_TRUE(r.status.ok()) << r.status;
    EXPECT_EQ(r.samples.size(), 20u);
    EXPECT_EQ(r.failed_count(), 1);
    std::map<int64_t, at::Tensor> out;
    for (auto& rec : TestLog::Get().Records("sink")) out[rec.sequence] = rec.x;
    return std::make_pair(r, out);
  };
  const std::map<int64_t, at::Tensor> reference = run(1).second;
  ASSERT_EQ(reference.size(), 19u);
  EXPECT_EQ(reference.count(7), 0u) << "sequence 7 failed in 'delay'";
  for (const int in_flight : {2, 3, 4, 8, 16}) {
    const auto [r, out] = run(in_flight);
    ASSERT_EQ(out.size(), 19u) << "max_in_flight " << in_flight;
    ASSERT_FALSE(r.samples[7].done);
    EXPECT_EQ(r.samples[7].failed_node, "delay");
    for (const auto& [seq, x] : reference) {
      ASSERT_EQ(out.count(seq), 1u) << "max_in_flight " << in_flight << ", sequence " << seq;
      EXPECT_TRUE(at::equal(x, out.at(seq))) << "max_in_flight " << in_flight << ", sequence " << seq;
    }
  }
}

TEST_F(RuntimeTest, LimiterBoundsSamplesInFlight) {
  const std::string graph = R"pb(
    executor { max_in_flight: 3 num_threads: 8 }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 30 shape: [1] } } }
    node { name: "enter" node: "CountEnterNode" input_stream: "IN:raw" output_stream: "OUT:a" }
    node { name: "delay" node: "FaultInjectNode" input_stream: "IN:a" output_stream: "OUT:b"
      options { [type.googleapis.com/tbp.FaultInjectOptions] { max_delay_us: 20000 } } }
    node { name: "exit" node: "CountExitSink" input_stream: "IN:b" }
  )pb";
  RunResult r = RunText(graph);
  ASSERT_TRUE(r.status.ok()) << r.status;
  EXPECT_EQ(r.samples.size(), 30u);
  EXPECT_LE(TestLog::Get().max_in_flight.load(), 3);
  // With 8 threads, unlimited nodes and delays of up to 20 ms the bound is reached even on a
  // loaded machine, so the check above has teeth.
  EXPECT_EQ(TestLog::Get().max_in_flight.load(), 3);
  EXPECT_EQ(TestLog::Get().in_flight.load(), 0);
}

TEST_F(RuntimeTest, ErrorMidStreamCancelsWithoutHangAndClosesEveryNode) {
  for (const char* mode : {"", "throw_exception: true"}) {
    TestLog::Get().Clear();
    const std::string graph = StrCat() << R"pb(
      executor { max_in_flight: 4 num_threads: 4 on_error: CANCEL }
      node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
        options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 1000 shape: [1] } } }
      node { name: "fault" node: "FaultInjectNode" input_stream: "IN:raw" output_stream: "OUT:b"
        max_concurrency: 1  # FIFO, so the failing sample is not starved by TBB's LIFO scheduling
        options { [type.googleapis.com/tbp.FaultInjectOptions] { fail_on_sequence: 5 message: "boom" )pb"
                                       << mode << R"pb( } } }
      node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:b" }
    )pb";
    const auto start = std::chrono::steady_clock::now();
    RunResult r = RunText(graph);
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(30));
    ASSERT_FALSE(r.status.ok());
    EXPECT_NE(r.status.message().find("node 'fault' (FaultInjectNode)"), std::string::npos) << r.status;
    EXPECT_NE(r.status.message().find("sample 'synthetic-1-1'"), std::string::npos) << r.status;
    EXPECT_NE(r.status.message().find("boom"), std::string::npos) << r.status;
    EXPECT_EQ(TestLog::Get().Events("close:sink"), 1);
    EXPECT_EQ(TestLog::Get().Events("open:sink"), 1);
    // The source stops right after the failure: at most the failing sample, the 4 the
    // limiter lets be in flight behind it and one prefetched emission; every started
    // sample is accounted for.
    EXPECT_LE(r.samples.size(), 11u);
    for (size_t k = 0; k < r.samples.size(); ++k) EXPECT_EQ(r.samples[k].sequence, static_cast<int64_t>(k));
    EXPECT_FALSE(r.samples[5].done);
  }
}

TEST_F(RuntimeTest, SkipPolicyRecordsTheFailedSampleAndFinishesTheRest) {
  auto base = ParseGraphText(OrderedGraph(12, 4, 4, 500), "base");
  ASSERT_TRUE(base.ok());
  auto overlay = ParseGraphText(R"pb(
    node { name: "delay" options { [type.googleapis.com/tbp.FaultInjectOptions] { fail_on_sequence: 6 message: "bad frame" } } }
  )pb",
                                "overlay");
  ASSERT_TRUE(overlay.ok());
  ASSERT_TRUE(MergeOverlay(&*base, *overlay).ok());
  auto built = BuildGraph(*base);
  ASSERT_TRUE(built.ok()) << built.status();
  RunResult r = RunGraph(*built, RunParams{});
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.samples.size(), 12u);
  EXPECT_EQ(r.failed_count(), 1);
  EXPECT_FALSE(r.samples[6].done);
  EXPECT_EQ(r.samples[6].failed_node, "delay");
  EXPECT_NE(r.samples[6].reason.find("bad frame"), std::string::npos);
  EXPECT_EQ(r.samples[6].sample_token, "synthetic-1-2");
  EXPECT_EQ(TestLog::Get().Records("sink").size(), 11u) << "the failed sample never reaches Process";
}

TEST_F(RuntimeTest, FanOutGatherAndJoinComputeTheDemoFormula) {
  const std::string dir = ::testing::TempDir() + "/tbp_demo_run_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  RunResult r = RunText(R"pb(
    executor { max_in_flight: 4 num_threads: 4 }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 6 samples_per_scene: 3 shape: [6, 4, 5] seed: 7 } } }
    node { name: "split" node: "SplitNode" input_stream: "TENSOR:raw" output_stream: "PARTS:rows" }
    node { name: "delay" node: "FaultInjectNode" input_stream: "IN:rows" output_stream: "OUT:rows2"
      options { [type.googleapis.com/tbp.FaultInjectOptions] { max_delay_us: 2000 } } }
    node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:rows2" output_stream: "TENSOR:scaled"
      options { [type.googleapis.com/tbp.ScaleOptions] { factor: 0.5 } } }
    node { name: "op" node: "TensorOpNode" input_stream: "TENSOR:scaled" output_stream: "TENSOR:act"
      options { [type.googleapis.com/tbp.TensorOpOptions] { impl: "tanh" } } }
    node { name: "gather" node: "GatherNode" input_stream: "PARTS:act" output_stream: "TENSORS:stacked" }
    node { name: "add" node: "AddNode" input_stream: "A:stacked" input_stream: "B:raw" output_stream: "SUM:sum" }
    node { name: "mean" node: "RunningMeanNode" input_stream: "TENSOR:sum" output_stream: "MEAN:mean" }
    node { name: "dump" node: "TensorDumpNode" input_stream: "TENSORS:mean" }
  )pb",
                        dir);
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.samples.size(), 6u);
  at::Tensor sum;
  for (int seq = 0; seq < 6; ++seq) {
    at::Generator gen = at::detail::createCPUGenerator(7 * 7919 + seq);
    at::Tensor x = at::randn({6, 4, 5}, gen, at::kFloat);
    at::Tensor y = at::tanh(x * 0.5) + x;
    if (seq % 3 == 0) sum = at::zeros_like(y);
    sum = sum + y;
    const std::string token = "synthetic-" + std::to_string(seq / 3) + "-" + std::to_string(seq % 3);
    auto written = ReadNpy(dir + "/samples/" + token + "/x.npy");
    ASSERT_TRUE(written.ok()) << written.status();
    EXPECT_TRUE(at::allclose(*written, sum / static_cast<double>(seq % 3 + 1), 1e-5, 1e-6)) << token;
  }
}

TEST_F(RuntimeTest, ProfilerTraceHasOneEventPerNodeInvocation) {
  const std::string dir = ::testing::TempDir() + "/tbp_profile_run_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  auto config = ParseGraphText(OrderedGraph(10, 5, 4, 200) + "profiler { enabled: true trace: true }", "t");
  ASSERT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  ASSERT_TRUE(graph.ok());
  RunResult r = RunGraph(*graph, RunParams{});
  ASSERT_TRUE(r.status.ok());
  ASSERT_TRUE(WriteRunOutputs(dir, r).ok());
  std::ifstream in(dir + "/profile.json");
  nlohmann::json trace = nlohmann::json::parse(in);  // throws (fails the test) if not JSON
  std::map<std::string, int> per_node;
  std::set<int> tids_with_names;
  for (const auto& e : trace["traceEvents"]) {
    if (e["ph"] == "X") {
      ++per_node[e["name"].get<std::string>()];
      EXPECT_TRUE(e.contains("ts") && e.contains("dur") && e.contains("pid") && e.contains("tid"));
    }
    if (e["ph"] == "M" && e["name"] == "thread_name") tids_with_names.insert(e["tid"].get<int>());
  }
  for (const char* node : {"source", "delay", "mean", "sink"}) EXPECT_EQ(per_node[node], 10) << node;
  for (const auto& e : trace["traceEvents"]) {
    if (e["ph"] == "X") EXPECT_TRUE(tids_with_names.count(e["tid"].get<int>())) << "unnamed thread";
  }
  ASSERT_EQ(r.profile.node_size(), 4);
  for (const auto& n : r.profile.node()) {
    EXPECT_EQ(n.service().count(), 10) << n.name();
    EXPECT_LE(n.service().p50_us(), n.service().p90_us());
    EXPECT_LE(n.service().p90_us(), n.service().p99_us());
  }
  EXPECT_EQ(r.profile.end_to_end().count(), 10);
  std::ifstream manifest(dir + "/manifest.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(manifest, line)) {
    auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["status"], "done");
    EXPECT_EQ(j["sequence"].get<int>(), lines++);
  }
  EXPECT_EQ(lines, 10);
}

TEST_F(RuntimeTest, BodiesRunWithConfiguredTorchThreadsAndInferenceMode) {
  const char* graph = R"pb(
    executor { num_threads: 4 max_in_flight: 2 %s }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 4 shape: [1] } } }
    node { name: "probe" node: "ThreadProbeNode" input_stream: "IN:raw" output_stream: "OUT:a" }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:a" }
  )pb";
  char text[2048];
  std::snprintf(text, sizeof(text), graph, "");
  RunResult r = RunText(text);
  ASSERT_TRUE(r.status.ok()) << r.status;
  EXPECT_EQ(r.intra_op_threads, 2) << "default: num_threads / max_in_flight";
  EXPECT_EQ(TestLog::Get().probe_threads.load(), 2);
  EXPECT_EQ(TestLog::Get().probe_inference.load(), 1);

  std::snprintf(text, sizeof(text), graph, "intra_op_threads: 3 inference_mode: false");
  r = RunText(text);
  ASSERT_TRUE(r.status.ok()) << r.status;
  EXPECT_EQ(TestLog::Get().probe_threads.load(), 3);
  EXPECT_EQ(TestLog::Get().probe_inference.load(), 0);
}

TEST_F(RuntimeTest, FanOutIntoAnOrderedNodeFailsEachSampleInsteadOfHanging) {
  RunResult r = RunText(R"pb(
    executor { max_in_flight: 2 }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 5 shape: [3, 2] } } }
    node { name: "split" node: "SplitNode" input_stream: "TENSOR:raw" output_stream: "PARTS:rows" }
    node { name: "mean" node: "RunningMeanNode" input_stream: "TENSOR:rows" output_stream: "MEAN:m" }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:m" }
  )pb");
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.samples.size(), 5u);
  for (const auto& s : r.samples) {
    EXPECT_FALSE(s.done);
    EXPECT_EQ(s.failed_node, "mean");
    EXPECT_NE(s.reason.find("ordered node received a fan-out of 3 parts"), std::string::npos) << s.reason;
  }
}

TEST_F(RuntimeTest, OpenFailureClosesNodesAlreadyOpenedAndNamesTheNode) {
  RunResult r = RunText(R"pb(
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] { num_samples: 3 shape: [1] } } }
    node { name: "enter" node: "CountEnterNode" input_stream: "IN:raw" output_stream: "OUT:a" }
    node { name: "op" node: "TensorOpNode" input_stream: "TENSOR:a" output_stream: "TENSOR:b"
      options { [type.googleapis.com/tbp.TensorOpOptions] { impl: "no_such_op" } } }
    node { name: "sink" node: "RecordingSink" input_stream: "TENSOR:b" }
  )pb");
  EXPECT_EQ(TestLog::Get().Events("open:enter"), 1);
  EXPECT_EQ(TestLog::Get().Events("close:enter"), 1) << "opened before the failure, so closed";
  EXPECT_EQ(TestLog::Get().Events("open:sink"), 0) << "after the failure, never opened";
  EXPECT_EQ(TestLog::Get().Events("close:sink"), 0);
  ASSERT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message().find("node 'op' (TensorOpNode) failed to open"), std::string::npos) << r.status;
  EXPECT_NE(r.status.message().find("no_such_op"), std::string::npos);
  EXPECT_NE(r.status.message().find("relu"), std::string::npos) << "lists what is registered";
  EXPECT_TRUE(r.samples.empty());
}

}  // namespace
}  // namespace tbp::testing
