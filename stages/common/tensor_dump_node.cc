#include "stages/common/tensor_dump_node.h"

#include <algorithm>
#include <filesystem>

#include "core/device_transfer.h"
#include "core/npy_tensor.h"
#include "core/registry.h"

namespace tbp::stages {
namespace fs = std::filesystem;
namespace {

StatusOr<at::Tensor> Encode(const NamedTensor& t, TensorDumpOptions::Encoding encoding) {
  const std::string& name = t.spec.name();
  switch (encoding) {
    case TensorDumpOptions::AS_IS: return t.tensor;
    case TensorDumpOptions::FLOAT16:
      TBP_RET_CHECK(at::isFloatingType(t.tensor.scalar_type()),
                    "tensor '" << name << "' is " << t.tensor.scalar_type() << ", FLOAT16 stores floating tensors");
      return t.tensor.to(at::kHalf);
    case TensorDumpOptions::ARGMAX_UINT8: {
      const std::string& layout = t.spec.layout();
      const size_t axis = layout.find('C');
      TBP_RET_CHECK(axis != std::string::npos && static_cast<int64_t>(layout.size()) == t.tensor.dim(),
                    "tensor '" << name << "' has layout '" << layout << "' for " << t.tensor.dim()
                               << " dims: ARGMAX_UINT8 needs a 'C' (class) axis");
      TBP_RET_CHECK(t.tensor.size(static_cast<int64_t>(axis)) <= 256,
                    "tensor '" << name << "' has " << t.tensor.size(static_cast<int64_t>(axis))
                               << " classes, ARGMAX_UINT8 stores at most 256");
      return t.tensor.argmax(static_cast<int64_t>(axis)).to(at::kByte);
    }
  }
  return InvalidArgumentError(StrCat() << "unknown TensorDumpOptions.Encoding " << static_cast<int>(encoding));
}

}  // namespace

NodeContract TensorDumpNode::Contract() {
  return NodeContract("Writes every tensor of each sample as <out>/<subdir>/<token>/<name>.npy.")
      .Input(kTensors, kTensorsType, "tensors to write")
      .Options<TensorDumpOptions>()
      .Unlimited();
}

Status TensorDumpNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<TensorDumpOptions>();
  TBP_RET_CHECK(!ctx.params().output_dir.empty(), "TensorDumpNode needs an output folder (--out)");
  root_ = (fs::path(ctx.params().output_dir) / options_.subdir()).string();
  TBP_RET_CHECK(
      options_.file_name_size() == 0 || options_.file_name_size() == options_.tensor_size(),
      "file_name needs one entry per tensor (" << options_.tensor_size() << "), got " << options_.file_name_size());
  TBP_RET_CHECK(options_.encoding_size() <= 1 ||
                    (options_.tensor_size() > 0 && options_.encoding_size() == options_.tensor_size()),
                "encoding needs one entry, or one per listed tensor (" << options_.tensor_size() << "), got "
                                                                       << options_.encoding_size());
  return OkStatus();
}

Status TensorDumpNode::Process(ProcessContext& ctx) {
  const Packet& in = ctx.Input(kTensors);
  TBP_RET_CHECK(!in.meta.sample_token().empty(), "packet has no sample token to name its folder");
  TBP_RET_CHECK(
      in.meta.sample_token().find('/') == std::string::npos && in.meta.sample_token().find("..") == std::string::npos,
      "sample token '" << in.meta.sample_token() << "' is not a safe folder name");
  if (options_.skip_empty() && std::none_of(options_.tensor().begin(), options_.tensor().end(),
                                            [&](const std::string& name) { return in.Find(name) != nullptr; })) {
    return OkStatus();
  }
  const fs::path dir = fs::path(root_) / in.meta.sample_token();
  std::error_code ec;
  fs::create_directories(dir, ec);
  TBP_RET_CHECK(!ec, "cannot create " << dir.string() << ": " << ec.message());
  // Files hold host tensors whichever device made them; only the written ones are copied.
  const auto on_host = [](const NamedTensor& t) { return NamedTensor{t.spec, ToHost(t.tensor)}; };
  const auto encoding = [&](int i) {
    return options_.encoding_size() == 0 ? TensorDumpOptions::AS_IS
                                         : options_.encoding(options_.encoding_size() == 1 ? 0 : i);
  };
  if (options_.tensor_size() == 0) {
    for (const NamedTensor& t : in.tensors) {
      TBP_ASSIGN_OR_RETURN(at::Tensor stored, Encode(on_host(t), encoding(0)));
      TBP_RETURN_IF_ERROR(WriteNpy((dir / (t.spec.name() + ".npy")).string(), stored));
    }
    return OkStatus();
  }
  for (int i = 0; i < options_.tensor_size(); ++i) {
    const NamedTensor* t = in.Find(options_.tensor(i));
    TBP_RET_CHECK(t != nullptr, "packet has no tensor '" << options_.tensor(i) << "' to write");
    const std::string file = options_.file_name_size() > 0 ? options_.file_name(i) : options_.tensor(i);
    TBP_ASSIGN_OR_RETURN(at::Tensor stored, Encode(on_host(*t), encoding(i)));
    TBP_RETURN_IF_ERROR(WriteNpy((dir / (file + ".npy")).string(), stored));
  }
  return OkStatus();
}

TBP_REGISTER_NODE(TensorDumpNode);

}  // namespace tbp::stages
