#include "stages/lift_splat/lift_splat_node.h"

#include <torch/torch.h>

#include <Eigen/Geometry>

#include "core/input_tensor.h"
#include "core/registry.h"
#include "geometry/bev_grid_options.h"
#include "geometry/matrix_tensor.h"
#include "geometry/rigid_transform.h"
#include "model/model_part.h"

namespace tbp::stages {
namespace {

StatusOr<ModulePtr> BuildLiftSplat(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const LiftSplatOptions*>(&message);
  TBP_RET_CHECK(options != nullptr,
                "lift-splat encoder needs tbp.LiftSplatOptions, got " << message.GetDescriptor()->full_name());
  TBP_ASSIGN_OR_RETURN(LiftSplatConfig config, LiftSplatConfigFromOptions(*options));
  return ModulePtr(std::make_shared<LiftSplatImpl>(config));
}

}  // namespace

StatusOr<LiftSplatConfig> LiftSplatConfigFromOptions(const LiftSplatOptions& o) {
  LiftSplatConfig c;
  c.in_channels = o.in_channels();
  c.context_channels = o.context_channels();
  c.depth_min = o.depth_min();
  c.depth_max = o.depth_max();
  c.depth_step = o.depth_step();
  c.grid = geometry::BevGridFrom(o.grid());
  c.z_min = o.z_min();
  c.z_max = o.z_max();
  c.image_height = o.image_height();
  c.image_width = o.image_width();
  TBP_RETURN_IF_ERROR(ValidateLiftSplatConfig(c));
  TBP_RET_CHECK(o.level() >= 0, "LiftSplatOptions.level must be >= 0, got " << o.level());
  return c;
}

StatusOr<at::Tensor> CameraToBevMatrices(const SampleRef& ref, const at::Tensor& sensor_to_ego,
                                         const at::Tensor& ego_to_global) {
  const RigidTransform& lidar = ref.lidar_ego_to_global();
  TBP_RETURN_IF_ERROR(
      geometry::CheckRigidTransform(lidar, StrCat() << "sample '" << ref.sample_token() << "' lidar_ego_to_global"));
  TBP_RET_CHECK(sensor_to_ego.dim() == 3 && sensor_to_ego.size(1) == 4 && sensor_to_ego.size(2) == 4,
                "sensor_to_ego must be [N, 4, 4], got " << sensor_to_ego.sizes());
  TBP_RET_CHECK(ego_to_global.sizes() == sensor_to_ego.sizes(),
                "ego_to_global " << ego_to_global.sizes() << " must match sensor_to_ego " << sensor_to_ego.sizes());
  const Eigen::Matrix4d bev_from_global = geometry::YawOnly(geometry::RigidFromProto(lidar).Matrix()).inverse();
  const int64_t n = sensor_to_ego.size(0);
  at::Tensor out = at::empty({n, 4, 4}, at::kFloat);
  for (int64_t i = 0; i < n; ++i) {
    const Eigen::Matrix4d m =
        bev_from_global * geometry::TensorToMatrix4d(ego_to_global[i]) * geometry::TensorToMatrix4d(sensor_to_ego[i]);
    out[i].copy_(geometry::Matrix4dToTensor(m, at::kFloat));
  }
  return out;
}

NodeContract LiftSplatNode::Contract() {
  return NodeContract("Lift-splat BEV encoder ('Warp' ablation): one frame's cameras into its own BEV frame.")
      .Input(kFrame, kTensorsType, "one sample's cameras: feat<l>, intrinsics, sensor_to_ego, ego_to_global")
      .Output(kBev, kTensorsType, "bev [C, X, Y] in the frame's own BEV frame")
      .Options<LiftSplatOptions>()
      .Unlimited();
}

Status LiftSplatNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<LiftSplatOptions>();
  TBP_ASSIGN_OR_RETURN(ModulePtr module, PrepareModelPart(ctx, "LiftSplatNode", options_, options_.init().seed()));
  module_ = std::dynamic_pointer_cast<LiftSplatImpl>(module);
  TBP_RET_CHECK(module_ != nullptr, "node '" << ctx.node_name() << "': encoder part is not a LiftSplat module");
  return OkStatus();
}

Status LiftSplatNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kFrame);
  const SampleRef* ref = in->MessageAs<SampleRef>();
  TBP_RET_CHECK(ref != nullptr, "frame packet carries no tbp.SampleRef");
  const std::string feat_name = "feat" + std::to_string(options_.level());
  TBP_ASSIGN_OR_RETURN(at::Tensor feats, InputTensor(*in, kFrame, feat_name, kAnyDtype, {{"N"}, {"C"}, {"H"}, {"W"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor intrinsics, InputTensor(*in, kFrame, "intrinsics", kAnyDtype, {{"N"}, {"R"}, {"C"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor sensor_to_ego,
                       InputTensor(*in, kFrame, "sensor_to_ego", kAnyDtype, {{"N"}, {"R"}, {"C"}}));
  TBP_ASSIGN_OR_RETURN(at::Tensor ego_to_global,
                       InputTensor(*in, kFrame, "ego_to_global", kAnyDtype, {{"N"}, {"R"}, {"C"}}));
  const int64_t n = feats.size(0);
  TBP_RET_CHECK(feats.size(1) == module_->config().in_channels, "tensor '" << feat_name << "' has " << feats.size(1)
                                                                           << " channels, the encoder expects "
                                                                           << module_->config().in_channels);
  TBP_RET_CHECK(intrinsics.size(0) == n && intrinsics.size(1) == 3 && intrinsics.size(2) == 3,
                "intrinsics must be [" << n << ", 3, 3], got " << intrinsics.sizes());
  TBP_RET_CHECK(sensor_to_ego.size(0) == n,
                "sensor_to_ego has " << sensor_to_ego.size(0) << " cameras, '" << feat_name << "' has " << n);
  TBP_ASSIGN_OR_RETURN(at::Tensor cam_to_bev, CameraToBevMatrices(*ref, sensor_to_ego, ego_to_global));
  const torch::Tensor bev = module_->forward(feats.unsqueeze(0), intrinsics.unsqueeze(0), cam_to_bev.unsqueeze(0));
  Packet out = ctx.NewPacket();
  out.message = in->message;
  out.Add("bev", bev.squeeze(0).contiguous(), "CXY");
  return ctx.Emit(kBev, std::move(out));
}

TBP_REGISTER_NODE(LiftSplatNode);
TBP_REGISTER_MODEL_PART(LiftSplatNode, "encoder", BuildLiftSplat);

}  // namespace tbp::stages
