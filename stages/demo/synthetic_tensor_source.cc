#include "stages/demo/synthetic_tensor_source.h"

#include <ATen/ATen.h>

#include "core/registry.h"

namespace tbp::stages {

NodeContract SyntheticTensorSource::Contract() {
  return NodeContract("Emits num_samples random tensors 'x', grouped into scenes.")
      .Output(kTensors, kTensorsType, "tensor 'x' per sample")
      .Options<SyntheticTensorSourceOptions>()
      .Serial();
}

Status SyntheticTensorSource::Open(OpenContext& ctx) {
  options_ = ctx.Options<SyntheticTensorSourceOptions>();
  TBP_RET_CHECK(options_.num_samples() >= 0, "num_samples must be >= 0");
  TBP_RET_CHECK(options_.samples_per_scene() > 0, "samples_per_scene must be > 0");
  shape_.assign(options_.shape().begin(), options_.shape().end());
  if (shape_.empty()) shape_ = {6, 16, 16};
  for (int64_t d : shape_) TBP_RET_CHECK(d > 0, "shape dims must be positive");
  layout_ = options_.layout();
  TBP_RET_CHECK(layout_.empty() || layout_.size() == shape_.size(),
                "layout '" << layout_ << "' needs one letter per dimension of the shape (" << shape_.size() << ")");
  next_ = 0;
  return OkStatus();
}

Status SyntheticTensorSource::Process(ProcessContext& ctx) {
  if (next_ >= options_.num_samples()) return StopStatus();
  const int64_t scene = next_ / options_.samples_per_scene();
  const int64_t index = next_ % options_.samples_per_scene();
  PacketMeta& meta = ctx.mutable_meta();
  meta.set_scene_token("scene-" + std::to_string(scene));
  meta.set_sample_token("synthetic-" + std::to_string(scene) + "-" + std::to_string(index));
  meta.set_index_in_scene(static_cast<int32_t>(index));
  at::Generator gen = at::detail::createCPUGenerator(options_.seed() * 7919 + next_);
  Packet packet = ctx.NewPacket();
  packet.Add("x", at::randn(shape_, gen, at::kFloat), layout_);
  ++next_;
  return ctx.Emit(kTensors, std::move(packet));
}

}  // namespace tbp::stages
