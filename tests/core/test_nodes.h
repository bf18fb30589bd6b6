// Nodes used only by the engine tests, and the log they write to.
//
// RecordingSink   TENSOR ->        records (sequence, sample token, tensor "x") per call
// CountEnterNode  IN -> OUT        +1 on a global in-flight counter, tracks its maximum
// CountExitSink   IN ->            -1 on that counter
// OtherTypeSource -> OUT:Other     a source whose port type differs from "Tensors"
// ThreadProbeNode IN -> OUT        records LibTorch's intra-op thread count and whether
//                                  InferenceMode is on, as seen inside the body
// Every node logs Open/Close/Reset calls by node name.
#pragma once

#include <atomic>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "core/graph_runtime.h"
#include "core/node.h"

namespace tbp::testing {

struct Recorded {
  int64_t sequence;
  std::string sample_token;
  std::string scene_token;
  at::Tensor x;
};

class TestLog {
 public:
  static TestLog& Get();
  void Clear();
  void Record(const std::string& node, Recorded r);
  void Count(const std::string& event);  // e.g. "open:sink", "close:sink", "reset:mean"
  std::vector<Recorded> Records(const std::string& node);
  int Events(const std::string& event);

  std::atomic<int> in_flight{0};
  std::atomic<int> probe_threads{-1};
  std::atomic<int> probe_inference{-1};
  std::atomic<int> max_in_flight{0};

 private:
  std::mutex mutex_;
  std::map<std::string, std::vector<Recorded>> records_;
  std::map<std::string, int> events_;
};

// Parses `pbtxt`, builds and runs it; fails the calling test on config errors.
RunResult RunText(const std::string& pbtxt, const std::string& out_dir = "");

}  // namespace tbp::testing
