// BackboneNode: image backbone + neck on one camera image (docs/model.md).
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            IMAGES    one camera's packet from ImageDecodeNode
//            FEATURES  the same packet without `image`, with feat0..feat{L-1} (finest first);
//                      the calibration and the SampleRef pass through, so a GatherNode after it
//                      gives the per-sample camera packet
//   Options  BackboneOptions: RESNET_FPN (torchvision ResNet-18/34/50/101 + FPN, the paper's
//            R101 C3..C5 -> 4 levels) or TINY (model/backbone/tiny_backbone.h).
//   Weights  model part "backbone" (model/model_part.h): the run's --checkpoint, else
//            `torchvision_weights` into the ResNet when set, else seeded.
//   Batched  (model/batched_node.h) image [..., 3, H, W] -> feat<l> [..., C, h_l, w_l], the
//            other tensors passed through, as Process does.
//   Device   the run's (core/device.h): the node uploads the decoded image itself (IMAGES is
//            its contract's uploading input); the features stay on the device, the
//            calibration that passes through stays on the host.
//   Concurrency: unlimited (eval-mode forward is stateless). In a streaming run each frame's
//   images pass once; the temporal buffer keeps the features for the later windows.
#pragma once

#include <c10/core/Device.h>

#include <memory>

#include "core/node.h"
#include "model/batched_node.h"
#include "proto/model_options.pb.h"
#include "stages/backbone/backbone_options.pb.h"

namespace tbp::model {
class ResNetFpnImpl;
class TinyBackboneImpl;
}  // namespace tbp::model

namespace tbp::stages {

class BackboneNode final : public Node, public model::BatchedNode {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kImages = "IMAGES";
  static constexpr const char* kFeatures = "FEATURES";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  StatusOr<std::vector<model::TensorBatch>> ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                         const model::BatchContext& context) override;
  model::ModulePtr PartModule() const override;

 private:
  // images [..., 3, H, W] -> one [..., C, h_l, w_l] per level, finest first.
  std::vector<at::Tensor> Features(const at::Tensor& images) const;

  BackboneOptions options_;
  c10::Device device_{c10::DeviceType::CPU};  // the run's, where the module lives
  std::shared_ptr<model::ResNetFpnImpl> resnet_fpn_;
  std::shared_ptr<model::TinyBackboneImpl> tiny_;
};

}  // namespace tbp::stages
