#include "stages/backbone/backbone_node.h"

#include <torch/torch.h>

#include "core/device.h"
#include "core/device_transfer.h"
#include "core/input_tensor.h"
#include "core/registry.h"
#include "model/backbone/resnet_fpn.h"
#include "model/backbone/state_dict_io.h"
#include "model/backbone/tiny_backbone.h"
#include "model/model_part.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildBackbone(const google::protobuf::Message& message) {
  const auto& o = dynamic_cast<const BackboneOptions&>(message);
  if (o.kind() == BackboneOptions::TINY)
    return model::ModulePtr(std::make_shared<model::TinyBackboneImpl>(o.out_channels()));
  model::ResNetFpnOptions r;
  r.depth = o.depth();
  if (o.stage_indices_size() > 0) r.stage_indices.assign(o.stage_indices().begin(), o.stage_indices().end());
  r.out_channels = o.out_channels();
  r.num_levels = o.num_levels();
  r.frozen_stages = o.frozen_stages();
  r.norm_eval = o.norm_eval();
  r.stride_in_1x1 = o.stride_in_1x1();
  TBP_RET_CHECK(r.depth == 18 || r.depth == 34 || r.depth == 50 || r.depth == 101,
                "BackboneOptions.depth must be 18, 34, 50 or 101, got " << r.depth);
  TBP_RET_CHECK(r.num_levels >= static_cast<int>(r.stage_indices.size()),
                "BackboneOptions.num_levels (" << r.num_levels << ") must be >= the number of stage_indices");
  return model::ModulePtr(std::make_shared<model::ResNetFpnImpl>(r));
}

// FEATURES' tensors for a backbone of `levels` levels: the image replaced by its features.
std::string FeatureTensors(int levels) { return FeatureLevels(0, levels, "") + "; ...IMAGES without image"; }

}  // namespace

NodeContract BackboneNode::Contract() {
  return NodeContract("Image backbone + neck on one camera image: multi-level features.")
      .TensorInput(kImages, "image: any[3, H, W]", "one camera and its calibration")
      .TensorOutput(kFeatures, FeatureTensors(BackboneOptions::default_instance().num_levels()),
                    "feat0..feat{L-1}, level l at stride 2^(l+2) (tiny) or the FPN's; the rest of IMAGES")
      .UploadsInput(kImages)
      .Options<BackboneOptions>()
      .Binding<BackboneOptions>([](const BackboneOptions& o) {
        ContractBinding b{{{"C", o.out_channels()}}, {}};
        b.ports[kFeatures] = FeatureTensors(o.num_levels());
        return b;
      })
      .Unlimited();
}

Status BackboneNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<BackboneOptions>();
  device_ = RunDevice(ctx.params());
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module,
                       model::PrepareModelPart(ctx, "BackboneNode", options_, options_.init().seed()));
  if (options_.kind() == BackboneOptions::TINY) {
    tiny_ = std::dynamic_pointer_cast<model::TinyBackboneImpl>(module);
  } else {
    resnet_fpn_ = std::dynamic_pointer_cast<model::ResNetFpnImpl>(module);
    // ImageNet weights are how a user starts training; a checkpoint already has them.
    if (ctx.params().Get("checkpoint").empty() && !options_.torchvision_weights().empty()) {
      Status loaded = model::LoadTorchvisionResNet(*resnet_fpn_->img_backbone, options_.torchvision_weights());
      if (!loaded.ok()) {
        return Status(loaded.code(), StrCat() << "node '" << ctx.node_name() << "': torchvision_weights "
                                              << options_.torchvision_weights() << ": " << loaded.message());
      }
      resnet_fpn_->eval();
    }
  }
  return OkStatus();
}

std::vector<at::Tensor> BackboneNode::Features(const at::Tensor& images) const {
  const torch::Tensor flat = model::MergeLeading(ToDevice(images, device_), 3);
  std::vector<torch::Tensor> levels = tiny_ ? tiny_->forward(flat) : resnet_fpn_->forward(flat);
  for (torch::Tensor& level : levels) level = model::SplitLeading(level, images, 3);
  return levels;
}

model::ModulePtr BackboneNode::PartModule() const {
  if (tiny_) return tiny_;
  return resnet_fpn_;
}

Status BackboneNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kImages);
  const NamedTensor& image_entry = *in->Find("image");  // the port's type checked it
  const at::Tensor& image = image_entry.tensor;
  const TensorSpec& image_spec = image_entry.spec;  // the features keep its metadata
  const std::vector<at::Tensor> levels = Features(image);
  Packet out = ctx.NewPacket();
  out.message = in->message;
  for (const NamedTensor& t : in->tensors) {
    if (t.spec.name() != "image") out.Add(t);
  }
  for (size_t l = 0; l < levels.size(); ++l) {
    NamedTensor feat;
    feat.spec = image_spec;
    feat.spec.set_name("feat" + std::to_string(l));
    feat.spec.set_layout("CHW");
    feat.tensor = levels[l].contiguous();
    out.Add(std::move(feat));
  }
  return ctx.Emit(kFeatures, std::move(out));
}

StatusOr<std::vector<model::TensorBatch>> BackboneNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                     const model::BatchContext&) {
  const at::Tensor images = inputs.at(0).at("image");  // the port's type checked it
  model::TensorBatch out = inputs.at(0);
  out.erase("image");
  const std::vector<at::Tensor> levels = Features(images);
  for (size_t l = 0; l < levels.size(); ++l) out["feat" + std::to_string(l)] = levels[l];
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(BackboneNode);
TBP_REGISTER_MODEL_PART(BackboneNode, "backbone", BuildBackbone);

}  // namespace tbp::stages
