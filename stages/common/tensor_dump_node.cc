#include "stages/common/tensor_dump_node.h"

#include <algorithm>
#include <filesystem>

#include "core/npy.h"
#include "core/registry.h"

namespace tbp::stages {
namespace fs = std::filesystem;

NodeContract TensorDumpNode::Contract() {
  return NodeContract("Writes every tensor of each sample as <out>/<subdir>/<token>/<name>.npy.")
      .Input("TENSORS", kTensorsType, "tensors to write")
      .Options<TensorDumpOptions>()
      .Unlimited();
}

Status TensorDumpNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<TensorDumpOptions>();
  TBP_RET_CHECK(!ctx.params().output_dir.empty(), "TensorDumpNode needs an output folder (--out)");
  root_ = (fs::path(ctx.params().output_dir) / options_.subdir()).string();
  TBP_RET_CHECK(options_.file_name_size() == 0 || options_.file_name_size() == options_.tensor_size(),
                "file_name needs one entry per tensor (" << options_.tensor_size() << "), got "
                                                         << options_.file_name_size());
  return OkStatus();
}

Status TensorDumpNode::Process(ProcessContext& ctx) {
  const Packet& in = ctx.Input("TENSORS");
  TBP_RET_CHECK(!in.meta.sample_token().empty(), "packet has no sample token to name its folder");
  TBP_RET_CHECK(in.meta.sample_token().find('/') == std::string::npos &&
                    in.meta.sample_token().find("..") == std::string::npos,
                "sample token '" << in.meta.sample_token() << "' is not a safe folder name");
  if (options_.skip_empty() &&
      std::none_of(options_.tensor().begin(), options_.tensor().end(),
                   [&](const std::string& name) { return in.Find(name) != nullptr; })) {
    return OkStatus();
  }
  const fs::path dir = fs::path(root_) / in.meta.sample_token();
  std::error_code ec;
  fs::create_directories(dir, ec);
  TBP_RET_CHECK(!ec, "cannot create " << dir.string() << ": " << ec.message());
  if (options_.tensor_size() == 0) {
    for (const NamedTensor& t : in.tensors) {
      TBP_RETURN_IF_ERROR(WriteNpy((dir / (t.spec.name() + ".npy")).string(), t.tensor));
    }
    return OkStatus();
  }
  for (int i = 0; i < options_.tensor_size(); ++i) {
    const NamedTensor* t = in.Find(options_.tensor(i));
    TBP_RET_CHECK(t != nullptr, "packet has no tensor '" << options_.tensor(i) << "' to write");
    const std::string file = options_.file_name_size() > 0 ? options_.file_name(i) : options_.tensor(i);
    TBP_RETURN_IF_ERROR(WriteNpy((dir / (file + ".npy")).string(), t->tensor));
  }
  return OkStatus();
}

TBP_REGISTER_NODE(TensorDumpNode);

}  // namespace tbp::stages
