#include "stages/lift_splat/lift_splat_node.h"

#include <torch/torch.h>

#include <Eigen/Geometry>

#include "core/device_transfer.h"
#include "core/input_tensor.h"
#include "core/registry.h"
#include "geometry/bev_grid_options.h"
#include "geometry/matrix_tensor.h"
#include "geometry/rigid_transform.h"
#include "model/model_part.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildLiftSplat(const google::protobuf::Message& message) {
  const auto* options = dynamic_cast<const LiftSplatOptions*>(&message);
  TBP_RET_CHECK(options != nullptr,
                "lift-splat encoder needs tbp.LiftSplatOptions, got " << message.GetDescriptor()->full_name());
  TBP_ASSIGN_OR_RETURN(model::LiftSplatConfig config, LiftSplatConfigFromOptions(*options));
  return model::ModulePtr(std::make_shared<model::LiftSplatImpl>(config));
}

// FRAME's tensors for an encoder that lifts feature level `level`.
std::string FrameTensors(int level) { return FeatureLevels(level, 1, "N, ") + "; " + kCameraCalibration; }

}  // namespace

StatusOr<model::LiftSplatConfig> LiftSplatConfigFromOptions(const LiftSplatOptions& o) {
  model::LiftSplatConfig c;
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
  TBP_RETURN_IF_ERROR(model::ValidateLiftSplatConfig(c));
  TBP_RET_CHECK(o.level() >= 0, "LiftSplatOptions.level must be >= 0, got " << o.level());
  return c;
}

StatusOr<at::Tensor> CameraToBevMatrices(const Eigen::Matrix4d& bev_to_global, const at::Tensor& sensor_to_ego,
                                         const at::Tensor& ego_to_global) {
  TBP_RET_CHECK(sensor_to_ego.dim() == 3 && sensor_to_ego.size(1) == 4 && sensor_to_ego.size(2) == 4,
                "sensor_to_ego must be [N, 4, 4], got " << sensor_to_ego.sizes());
  TBP_RET_CHECK(ego_to_global.sizes() == sensor_to_ego.sizes(),
                "ego_to_global " << ego_to_global.sizes() << " must match sensor_to_ego " << sensor_to_ego.sizes());
  const Eigen::Matrix4d bev_from_global = bev_to_global.inverse();
  const int64_t n = sensor_to_ego.size(0);
  // Read and made on the host (Eigen); the node uploads the result.
  const at::Tensor s2e = ToHost(sensor_to_ego), e2g = ToHost(ego_to_global);
  at::Tensor out = at::empty({n, 4, 4}, at::kFloat);
  for (int64_t i = 0; i < n; ++i) {
    const Eigen::Matrix4d m = bev_from_global * geometry::TensorToMatrix4d(e2g[i]) * geometry::TensorToMatrix4d(s2e[i]);
    out[i].copy_(geometry::Matrix4dToTensor(m, at::kFloat));
  }
  return out;
}

StatusOr<at::Tensor> CameraToBevMatrices(const SampleRef& ref, const at::Tensor& sensor_to_ego,
                                         const at::Tensor& ego_to_global) {
  TBP_ASSIGN_OR_RETURN(
      const Eigen::Matrix4d bev_to_global,
      geometry::BevFrameToGlobal(ref.lidar_ego_to_global(),
                                 StrCat() << "sample '" << ref.sample_token() << "' lidar_ego_to_global",
                                 /*unit_rotation=*/false));
  return CameraToBevMatrices(bev_to_global, sensor_to_ego, ego_to_global);
}

NodeContract LiftSplatNode::Contract() {
  return NodeContract("Lift-splat BEV encoder ('Warp' ablation): one frame's cameras into its own BEV frame.")
      .TensorInput(kFrame, FrameTensors(LiftSplatOptions::default_instance().level()),
                   "one sample's N cameras: feature level `level` (feat<level>), calibration and poses")
      .TensorOutput(kBev, "bev: compute[C_ctx, X, Y]", "in the frame's own BEV frame")
      .Options<LiftSplatOptions>()
      .Binding<LiftSplatOptions>([](const LiftSplatOptions& o) {
        ContractBinding b{{{"C", o.in_channels()}, {"C_ctx", o.context_channels()}}, {}};
        BindGrid(o.grid(), &b);
        b.ports[kFrame] = FrameTensors(o.level());
        return b;
      })
      .Unlimited();
}

Status LiftSplatNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<LiftSplatOptions>();
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module,
                       model::PrepareModelPart(ctx, "LiftSplatNode", options_, options_.init().seed()));
  module_ = std::dynamic_pointer_cast<model::LiftSplatImpl>(module);
  TBP_RET_CHECK(module_ != nullptr, "node '" << ctx.node_name() << "': encoder part is not a LiftSplat module");
  return OkStatus();
}

Status LiftSplatNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kFrame);
  const SampleRef* ref = in->MessageAs<SampleRef>();
  TBP_RET_CHECK(ref != nullptr, "frame packet carries no tbp.SampleRef");
  const std::string feat_name = "feat" + std::to_string(options_.level());
  // The port's type checked every tensor: one N for all, C = in_channels, 3x3 and 4x4 matrices.
  const at::Tensor feats = in->Find(feat_name)->tensor, intrinsics = in->Find("intrinsics")->tensor;
  const at::Tensor sensor_to_ego = in->Find("sensor_to_ego")->tensor, ego_to_global = in->Find("ego_to_global")->tensor;
  TBP_ASSIGN_OR_RETURN(at::Tensor cam_to_bev, CameraToBevMatrices(*ref, sensor_to_ego, ego_to_global));
  const torch::Tensor bev = Encode(feats, intrinsics, cam_to_bev);
  Packet out = ctx.NewPacket();
  out.message = in->message;
  out.Add("bev", bev.contiguous(), "CXY");
  return ctx.Emit(kBev, std::move(out));
}

at::Tensor LiftSplatNode::Encode(const at::Tensor& feats, const at::Tensor& intrinsics,
                                 const at::Tensor& cam_to_bev) const {
  // The module moves the host calibration to the features' device itself.
  const torch::Tensor bev = module_->forward(model::MergeLeading(feats, 4), model::MergeLeading(intrinsics, 3),
                                             model::MergeLeading(cam_to_bev, 3));
  return model::SplitLeading(bev, feats, 4);
}

model::ModulePtr LiftSplatNode::PartModule() const { return module_; }

StatusOr<std::vector<model::TensorBatch>> LiftSplatNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                      const model::BatchContext& context) {
  const model::TensorBatch& in = inputs.at(0);
  const std::string feat_name = "feat" + std::to_string(options_.level());
  // The port's type checked them, as in Process.
  const at::Tensor &feats = in.at(feat_name), &intrinsics = in.at("intrinsics");
  const at::Tensor &sensor_to_ego = in.at("sensor_to_ego"), &ego_to_global = in.at("ego_to_global");
  const at::Tensor s2e = model::MergeLeading(sensor_to_ego, 3), e2g = model::MergeLeading(ego_to_global, 3);
  const at::Tensor poses = model::MergeLeading(ToHost(context.frame_bev_to_global), 2);
  TBP_RET_CHECK(poses.size(0) == s2e.size(0),
                "input " << kFrame << " holds " << s2e.size(0) << " frames, the batch's poses " << poses.size(0));
  std::vector<at::Tensor> cam_to_bev;
  for (int64_t l = 0; l < s2e.size(0); ++l) {
    TBP_ASSIGN_OR_RETURN(at::Tensor m, CameraToBevMatrices(geometry::TensorToMatrix4d(poses[l]), s2e[l], e2g[l]));
    cam_to_bev.push_back(m);
  }
  const at::Tensor stacked = model::SplitLeading(at::stack(cam_to_bev, 0), sensor_to_ego, 3);
  model::TensorBatch out;
  out["bev"] = Encode(feats, intrinsics, stacked);
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(LiftSplatNode);
TBP_REGISTER_MODEL_PART(LiftSplatNode, "encoder", BuildLiftSplat);

}  // namespace tbp::stages
