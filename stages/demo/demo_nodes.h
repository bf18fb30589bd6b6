// Small compute nodes of the demo graph; each exercises one engine feature.
//
// ScaleNode       TENSOR -> TENSOR    multiplies every tensor by `factor`; unlimited.
// SplitNode       TENSOR -> PARTS     fan-out: one packet per slice along `dim` (e.g. per
//                                     camera); unlimited.
// AddNode         A, B -> SUM         two-input join: elementwise sum of same-named
//                                     tensors; unlimited.
// RunningMeanNode TENSOR -> MEAN      ordered and stateful: mean of every tensor over the
//                                     samples of the current scene so far; Reset() at a
//                                     scene change.
// TensorOpNode    TENSOR -> TENSOR    applies the registered "TensorOp" implementation
//                                     named by `impl` (this library: relu, tanh, clamp;
//                                     plugins add more): a config switch, not a rebuild.
// Example (configs/demo.pbtxt has the whole graph):
//   node { name: "scale" node: "ScaleNode" input_stream: "TENSOR:parts"
//          output_stream: "TENSOR:scaled"
//          options { [type.googleapis.com/tbp.ScaleOptions] { factor: 0.5 } } }
#pragma once

#include <map>

#include "core/node.h"
#include "core/plugin_api.h"
#include "stages/demo/demo_options.pb.h"
#include "stages/demo/tensor_op.h"

namespace tbp::stages {

class ScaleNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensor = "TENSOR";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  double factor_ = 1.0;
};

class SplitNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensor = "TENSOR";
  static constexpr const char* kParts = "PARTS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  int dim_ = 0;
};

class AddNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kA = "A";
  static constexpr const char* kB = "B";
  static constexpr const char* kSum = "SUM";

  static NodeContract Contract();
  Status Process(ProcessContext& ctx) override;
};

class RunningMeanNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensor = "TENSOR";
  static constexpr const char* kMean = "MEAN";

  static NodeContract Contract();
  Status Process(ProcessContext& ctx) override;
  Status Reset() override;

 private:
  std::map<std::string, at::Tensor> sums_;
  int64_t count_ = 0;
};

class TensorOpNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensor = "TENSOR";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  std::unique_ptr<TensorOp> op_;
};

// The demo's TensorOp implementations (relu, tanh, clamp), registered through `registrar`.
void AddDemoTensorOps(PluginRegistrar& registrar);

}  // namespace tbp::stages
