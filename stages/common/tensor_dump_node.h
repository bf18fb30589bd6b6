// TensorDumpNode: a sink writing each sample's tensors as NumPy files.
//
//   Inputs   TENSORS Tensors  written to <out>/<subdir>/<sample token>/<tensor name>.npy
//   Options  TensorDumpOptions (subdir, which tensors, their file names, how each is stored:
//            as is, float16, or the class argmax as uint8). A listed tensor the packet lacks,
//            or one its encoding does not fit (FLOAT16 of integers, ARGMAX_UINT8 without a 'C'
//            axis in its layout), fails the sample with the tensor's name.
//   Concurrency: unlimited (one folder per sample; files are written atomically).
// Example:
//   node { name: "dump" node: "TensorDumpNode" input_stream: "TENSORS:result" }
#pragma once

#include "core/node.h"
#include "stages/common/common_options.pb.h"

namespace tbp::stages {

class TensorDumpNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kTensors = "TENSORS";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  TensorDumpOptions options_;
  std::string root_;
};

}  // namespace tbp::stages
