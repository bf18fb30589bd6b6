// SyntheticTensorSource: the demo graph's source, a reproducible stream of random tensors
// grouped into scenes, so the engine can be run end to end before the dataset stages exist.
//
//   Outputs  TENSORS  Tensors  tensor "x" of `shape` (default [6, 16, 16]), values drawn
//                              from N(0, 1) seeded by (seed, sequence); sample tokens
//                              "synthetic-<scene>-<index>", scene tokens "scene-<scene>"
//   Options  SyntheticTensorSourceOptions (num_samples, samples_per_scene, shape, seed)
//   Concurrency: source (called serially until it stops).
#pragma once

#include "core/node.h"
#include "stages/demo/demo_options.pb.h"

namespace tbp::stages {

class SyntheticTensorSource final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensors = "TENSORS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  int64_t SizeHint() const override { return options_.num_samples(); }

 private:
  SyntheticTensorSourceOptions options_;
  std::vector<int64_t> shape_;
  std::string layout_;
  int64_t next_ = 0;
};

}  // namespace tbp::stages
