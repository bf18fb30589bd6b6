#include "stages/demo/demo_nodes.h"

#include <ATen/ATen.h>

#include "core/plugin_api.h"
#include "core/registry.h"

namespace tbp::stages {

// --- ScaleNode -------------------------------------------------------------------------

NodeContract ScaleNode::Contract() {
  return NodeContract("Multiplies every tensor by a factor.")
      .Input(kTensor, kTensorsType)
      .Output(kTensor, kTensorsType)
      .Options<ScaleOptions>()
      .Unlimited();
}

Status ScaleNode::Open(OpenContext& ctx) {
  factor_ = ctx.Options<ScaleOptions>().factor();
  return OkStatus();
}

Status ScaleNode::Process(ProcessContext& ctx) {
  Packet out = ctx.NewPacket();
  for (const NamedTensor& t : ctx.Input(kTensor).tensors) {
    out.Add(NamedTensor{t.spec, t.tensor * factor_});
  }
  return ctx.Emit(kTensor, std::move(out));
}

// --- SplitNode -------------------------------------------------------------------------

NodeContract SplitNode::Contract() {
  return NodeContract("Fan-out: one packet per slice of every tensor along a dimension.")
      .Input(kTensor, kTensorsType)
      .Output(kParts, kTensorsType, "n packets, part k holds slice k")
      .Options<SplitOptions>()
      .Unlimited();
}

Status SplitNode::Open(OpenContext& ctx) {
  dim_ = ctx.Options<SplitOptions>().dim();
  return OkStatus();
}

Status SplitNode::Process(ProcessContext& ctx) {
  const Packet& in = ctx.Input(kTensor);
  TBP_RET_CHECK(!in.tensors.empty(), "packet has no tensors to split");
  const int64_t n = in.tensors.front().tensor.size(dim_);
  for (int64_t k = 0; k < n; ++k) {
    Packet part = ctx.NewPacket();
    for (const NamedTensor& t : in.tensors) {
      TBP_RET_CHECK(t.tensor.size(dim_) == n,
                    "tensor '" << t.spec.name() << "' has " << t.tensor.size(dim_) << " slices, not " << n);
      part.Add(NamedTensor{t.spec, t.tensor.select(dim_, k)});
    }
    TBP_RETURN_IF_ERROR(ctx.Emit(kParts, std::move(part)));
  }
  return OkStatus();
}

// --- AddNode ---------------------------------------------------------------------------

NodeContract AddNode::Contract() {
  return NodeContract("Elementwise sum of the same-named tensors of two packets.")
      .Input(kA, kTensorsType)
      .Input(kB, kTensorsType)
      .Output(kSum, kTensorsType)
      .Unlimited();
}

Status AddNode::Process(ProcessContext& ctx) {
  const Packet& a = ctx.Input(kA);
  const Packet& b = ctx.Input(kB);
  Packet out = ctx.NewPacket();
  for (const NamedTensor& t : a.tensors) {
    TBP_ASSIGN_OR_RETURN(at::Tensor other, b.Get(t.spec.name()));
    out.Add(NamedTensor{t.spec, t.tensor + other});
  }
  return ctx.Emit(kSum, std::move(out));
}

// --- RunningMeanNode -------------------------------------------------------------------

NodeContract RunningMeanNode::Contract() {
  return NodeContract("Mean of each tensor over the samples of the current scene so far.")
      .Input(kTensor, kTensorsType)
      .Output(kMean, kTensorsType)
      .Ordered();
}

Status RunningMeanNode::Reset() {
  sums_.clear();
  count_ = 0;
  return OkStatus();
}

Status RunningMeanNode::Process(ProcessContext& ctx) {
  ++count_;
  Packet out = ctx.NewPacket();
  for (const NamedTensor& t : ctx.Input(kTensor).tensors) {
    at::Tensor& sum = sums_[t.spec.name()];
    sum = sum.defined() ? sum + t.tensor : t.tensor.clone();
    out.Add(NamedTensor{t.spec, sum / static_cast<double>(count_)});
  }
  return ctx.Emit(kMean, std::move(out));
}

// --- TensorOpNode ----------------------------------------------------------------------

NodeContract TensorOpNode::Contract() {
  return NodeContract("Applies the TensorOp implementation named by `impl` to every tensor.")
      .Input(kTensor, kTensorsType)
      .Output(kTensor, kTensorsType)
      .Options<TensorOpOptions>()
      .Unlimited();
}

Status TensorOpNode::Open(OpenContext& ctx) {
  const auto& options = ctx.Options<TensorOpOptions>();
  TBP_ASSIGN_OR_RETURN(
      op_, CreateImplementationAs<TensorOp>(kTensorOpInterface, options.impl(),
                                            options.has_impl_options() ? &options.impl_options() : nullptr));
  return OkStatus();
}

Status TensorOpNode::Process(ProcessContext& ctx) {
  Packet out = ctx.NewPacket();
  for (const NamedTensor& t : ctx.Input(kTensor).tensors) out.Add(NamedTensor{t.spec, op_->Apply(t.tensor)});
  return ctx.Emit(kTensor, std::move(out));
}

// --- built-in TensorOps ----------------------------------------------------------------

namespace {

class ReluOp final : public TensorOp {
 public:
  at::Tensor Apply(const at::Tensor& x) const override { return at::relu(x); }
};

class TanhOp final : public TensorOp {
 public:
  at::Tensor Apply(const at::Tensor& x) const override { return at::tanh(x); }
};

class ClampOp final : public TensorOp {
 public:
  Status Configure(const google::protobuf::Message& options) override {
    const auto& o = dynamic_cast<const ClampOpOptions&>(options);
    TBP_RET_CHECK(o.min() <= o.max(), "clamp min " << o.min() << " > max " << o.max());
    min_ = o.min();
    max_ = o.max();
    return OkStatus();
  }
  at::Tensor Apply(const at::Tensor& x) const override { return at::clamp(x, min_, max_); }

 private:
  double min_ = -1, max_ = 1;
};

template <typename Op>
ImplementationInfo OpInfo(const char* name, const char* doc, const google::protobuf::Message* options) {
  return {kTensorOpInterface, name, doc, options, [] { return std::make_unique<Op>(); }, ""};
}

}  // namespace

void AddDemoTensorOps(PluginRegistrar& registrar) {
  registrar.AddImplementation(OpInfo<ReluOp>("relu", "max(x, 0)", nullptr));
  registrar.AddImplementation(OpInfo<TanhOp>("tanh", "tanh(x)", nullptr));
  registrar.AddImplementation(OpInfo<ClampOp>("clamp", "clamp(x, min, max)", &ClampOpOptions::default_instance()));
}

}  // namespace tbp::stages
