#include "tests/core/test_nodes.h"

#include <gtest/gtest.h>

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <cstdio>
#include <cstdlib>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/registry.h"
#include "stages/demo/demo_registration.h"
#include "stages/stages.h"

namespace tbp::testing {

// The runtime tests also run built-in nodes (sources, gather, dump). Nothing else in this
// binary calls into libtbp_stages, so without this reference the linker would drop the library
// as unneeded and none of them would be registered.
[[maybe_unused]] const int kBuiltinNodeTypes = stages::LinkBuiltinStages();

// And the demo and test nodes (stages/demo/), which tbp itself does not have.
[[maybe_unused]] const bool kDemoNodes = [] {
  const Status s = stages::RegisterDemoNodesOnce("libtbp_demo_nodes (linked)");
  if (!s.ok()) {
    std::fprintf(stderr, "registering the demo nodes failed: %s\n", s.ToString().c_str());
    std::abort();
  }
  return true;
}();

TestLog& TestLog::Get() {
  static TestLog log;
  return log;
}

void TestLog::Clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  records_.clear();
  events_.clear();
  in_flight = 0;
  max_in_flight = 0;
  probe_threads = -1;
  probe_inference = -1;
}

void TestLog::Record(const std::string& node, Recorded r) {
  std::lock_guard<std::mutex> lock(mutex_);
  records_[node].push_back(std::move(r));
}

void TestLog::Count(const std::string& event) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++events_[event];
}

std::vector<Recorded> TestLog::Records(const std::string& node) {
  std::lock_guard<std::mutex> lock(mutex_);
  return records_[node];
}

int TestLog::Events(const std::string& event) {
  std::lock_guard<std::mutex> lock(mutex_);
  return events_[event];
}

namespace {

// Logs Open/Close/Reset of every test node.
class LoggingNode : public Node {
 public:
  Status Open(OpenContext& ctx) override {
    name_ = ctx.node_name();
    TestLog::Get().Count("open:" + name_);
    return OkStatus();
  }
  Status Close(CloseContext& ctx) override {
    TestLog::Get().Count("close:" + ctx.node_name());
    return OkStatus();
  }
  Status Reset() override {
    TestLog::Get().Count("reset:" + name_);
    return OkStatus();
  }

 protected:
  std::string name_;
};

class RecordingSink final : public LoggingNode {
 public:
  static NodeContract Contract() { return NodeContract().Input("TENSOR", kTensorsType).Unlimited(); }
  Status Process(ProcessContext& ctx) override {
    const Packet& p = ctx.Input("TENSOR");
    const NamedTensor* x = p.Find("x");
    TestLog::Get().Record(
        name_, {p.meta.sequence(), p.meta.sample_token(), p.meta.scene_token(), x ? x->tensor : at::Tensor()});
    return OkStatus();
  }
};

class CountEnterNode final : public LoggingNode {
 public:
  static NodeContract Contract() {
    return NodeContract().Input("IN", kTensorsType).Output("OUT", kTensorsType).Unlimited();
  }
  Status Process(ProcessContext& ctx) override {
    auto& log = TestLog::Get();
    const int now = ++log.in_flight;
    int seen = log.max_in_flight.load();
    while (now > seen && !log.max_in_flight.compare_exchange_weak(seen, now)) {
    }
    return ctx.Emit("OUT", ctx.InputPtr("IN"));
  }
};

class CountExitSink final : public LoggingNode {
 public:
  static NodeContract Contract() { return NodeContract().Input("IN", kTensorsType).Unlimited(); }
  Status Process(ProcessContext&) override {
    --TestLog::Get().in_flight;
    return OkStatus();
  }
};

class OtherTypeSource final : public LoggingNode {
 public:
  static NodeContract Contract() { return NodeContract().Output("OUT", "Other"); }
  Status Process(ProcessContext&) override { return StopStatus(); }
};

class ThreadProbeNode final : public LoggingNode {
 public:
  static NodeContract Contract() {
    return NodeContract().Input("IN", kTensorsType).Output("OUT", kTensorsType).Unlimited();
  }
  Status Process(ProcessContext& ctx) override {
    TestLog::Get().probe_threads = at::get_num_threads();
    TestLog::Get().probe_inference = c10::InferenceMode::is_enabled() ? 1 : 0;
    return ctx.Emit("OUT", ctx.InputPtr("IN"));
  }
};

}  // namespace

TBP_REGISTER_NODE(ThreadProbeNode);
TBP_REGISTER_NODE(RecordingSink);
TBP_REGISTER_NODE(CountEnterNode);
TBP_REGISTER_NODE(CountExitSink);
TBP_REGISTER_NODE(OtherTypeSource);

RunResult RunText(const std::string& pbtxt, const std::string& out_dir) {
  auto config = ParseGraphText(pbtxt, "test.pbtxt");
  EXPECT_TRUE(config.ok()) << config.status();
  if (!config.ok()) return {};
  auto graph = BuildGraph(*config);
  EXPECT_TRUE(graph.ok()) << graph.status();
  if (!graph.ok()) return {};
  RunParams params;
  params.output_dir = out_dir;
  return RunGraph(*graph, params);
}

}  // namespace tbp::testing
