#include "stages/posesync/posesync_node.h"

#include <torch/torch.h>

#include "core/device.h"
#include "core/device_transfer.h"
#include "core/input_tensor.h"
#include "core/registry.h"
#include "geometry/bev_grid_options.h"
#include "model/model_part.h"
#include "model/posesync/posesync_encoder.h"
#include "model/posesync/posesync_ops.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {
namespace {

StatusOr<model::ModulePtr> BuildEncoder(const google::protobuf::Message& message) {
  TBP_ASSIGN_OR_RETURN(model::PoseSyncEncoderConfig config,
                       EncoderConfigFromOptions(dynamic_cast<const PoseSyncOptions&>(message)));
  return model::ModulePtr(std::make_shared<model::PoseSyncEncoderImpl>(config));
}

// FRAME's tensors for an encoder of `levels` feature levels.
std::string FrameTensors(int levels) {
  return FeatureLevels(0, levels, "N, ") + "; " + kCameraCalibration + "; bev_to_global: any[4, 4]";
}

}  // namespace

StatusOr<model::PoseSyncEncoderConfig> EncoderConfigFromOptions(const PoseSyncOptions& o) {
  const geometry::BevGrid grid = geometry::BevGridFrom(o.grid());
  TBP_RET_CHECK(grid.rows() > 0 && grid.cols() > 0, "PoseSyncOptions.grid has no cells");
  TBP_RET_CHECK(o.embed_dims() > 0 && o.heads() > 0 && o.embed_dims() % o.heads() == 0,
                "PoseSyncOptions.embed_dims (" << o.embed_dims() << ") must be a positive multiple of heads ("
                                               << o.heads() << ")");
  TBP_RET_CHECK(o.anchors() >= 1 && o.points() % o.anchors() == 0,
                "PoseSyncOptions.points (" << o.points() << ") must be a multiple of anchors (" << o.anchors() << ")");
  TBP_RET_CHECK(o.layers() >= 1 && o.levels() >= 1 && o.cameras() >= 1,
                "PoseSyncOptions: layers, levels and cameras must be >= 1");
  TBP_RET_CHECK(o.cross_offset_init_pixels() >= 0,
                "PoseSyncOptions.cross_offset_init_pixels must be >= 0, got " << o.cross_offset_init_pixels());
  model::PoseSyncEncoderConfig c;
  c.rows = grid.rows();
  c.cols = grid.cols();
  c.cameras = o.cameras();
  c.anchors = o.anchors();
  c.layers = o.layers();
  c.ffn_dims = o.ffn_dims();
  c.self_attention = o.self_attention();
  c.self_attention_points = o.self_attention_points();
  c.cross.embed_dims = o.embed_dims();
  c.cross.heads = o.heads();
  c.cross.levels = o.levels();
  c.cross.points = o.points();
  c.cross.dropout = o.dropout();
  c.cross.offset_init_pixels = o.cross_offset_init_pixels();
  TBP_RET_CHECK(o.inference_chunk() > 0, "PoseSyncOptions.inference_chunk must be > 0, got " << o.inference_chunk());
  c.fused_inference = o.fused_inference();
  c.inference_chunk = o.inference_chunk();
  return c;
}

NodeContract PoseSyncNode::Contract() {
  return NodeContract("PoseSync BEV encoder: one window frame's cameras sampled from the present BEV grid.")
      .TensorInput(kFrame, FrameTensors(PoseSyncOptions::default_instance().levels()),
                   "one frame of the window: feat0..feat{levels-1}, calibration and poses of its N cameras, "
                   "the present's BEV pose")
      .TensorOutput(kBev, "bev: compute[C, X, Y]; frame_valid?: uint8[]",
                    "in the present ego frame; frame_valid when the frame had one")
      .Options<PoseSyncOptions>()
      .Binding<PoseSyncOptions>([](const PoseSyncOptions& o) {
        ContractBinding b{{{"N", o.cameras()}, {"C", o.embed_dims()}}, {}};
        BindGrid(o.grid(), &b);
        b.ports[kFrame] = FrameTensors(o.levels());
        return b;
      })
      .Unlimited();
}

Status PoseSyncNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<PoseSyncOptions>();
  device_ = RunDevice(ctx.params());
  TBP_ASSIGN_OR_RETURN(model::ModulePtr module,
                       model::PrepareModelPart(ctx, "PoseSyncNode", options_, options_.init().seed()));
  encoder_ = std::dynamic_pointer_cast<model::PoseSyncEncoderImpl>(module);
  model::PillarOptions pillars;
  pillars.grid = geometry::BevGridFrom(options_.grid());
  pillars.z_min = options_.z_min();
  pillars.z_max = options_.z_max();
  pillars.anchors = options_.anchors();
  pillars_ = model::PillarPoints(pillars, device_);
  return OkStatus();
}

Status PoseSyncNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kFrame);
  const model::PoseSyncEncoderConfig& config = encoder_->config();
  // The port's type checked every tensor: N = cameras, C = embed_dims, levels of them.
  auto tensor = [&](const std::string& name) { return in->Find(name)->tensor; };
  std::vector<torch::Tensor> feats;
  for (int64_t l = 0; l < config.cross.levels; ++l) feats.push_back(tensor("feat" + std::to_string(l)));
  const at::Tensor intrinsics = tensor("intrinsics"), sensor_to_ego = tensor("sensor_to_ego");
  const at::Tensor ego_to_global = tensor("ego_to_global"), bev_to_global = tensor("bev_to_global");
  const torch::Tensor bev = Encode(feats, intrinsics, sensor_to_ego, ego_to_global, bev_to_global);  // [C, X, Y]
  Packet out = ctx.NewPacket();
  out.message = in->message;
  out.Add("bev", bev.contiguous(), "CXY");
  if (const NamedTensor* valid = in->Find("frame_valid")) out.Add(*valid);
  return ctx.Emit(kBev, std::move(out));
}

at::Tensor PoseSyncNode::Encode(const std::vector<at::Tensor>& feats, const at::Tensor& intrinsics,
                                const at::Tensor& sensor_to_ego, const at::Tensor& ego_to_global,
                                const at::Tensor& bev_to_global) const {
  // The cameras' geometry is a few small matrices, made on the host; only the projections go to
  // the device, where the pillars are.
  const at::Tensor k = model::MergeLeading(ToHost(intrinsics), 3), s2e = model::MergeLeading(ToHost(sensor_to_ego), 3),
                   e2g = model::MergeLeading(ToHost(ego_to_global), 3),
                   g = model::MergeLeading(ToHost(bev_to_global), 2);
  // Each run of frames with one target grid (a sample's window: its present) in one call.
  std::vector<at::Tensor> projections;
  for (int64_t begin = 0, end = 0; begin < k.size(0); begin = end) {
    for (end = begin + 1; end < k.size(0) && at::equal(g[end], g[begin]);) ++end;
    const int64_t n = end - begin;
    projections.push_back(
        model::ProjectionMatrices(k.narrow(0, begin, n), s2e.narrow(0, begin, n), e2g.narrow(0, begin, n), g[begin]));
  }
  const at::Tensor projection = ToDevice(projections.size() == 1 ? projections[0] : at::cat(projections, 0), device_);
  auto [locations, mask] = model::ProjectPillars(projection, pillars_, options_.image_height(), options_.image_width());
  std::vector<torch::Tensor> merged;
  for (const at::Tensor& f : feats) merged.push_back(model::MergeLeading(f, 4));
  const torch::Tensor bev = encoder_->forward(merged, locations, mask);  // [L, C, X, Y]
  return model::SplitLeading(bev, bev_to_global, 2);
}

model::ModulePtr PoseSyncNode::PartModule() const { return encoder_; }

StatusOr<std::vector<model::TensorBatch>> PoseSyncNode::ForwardBatch(const std::vector<model::TensorBatch>& inputs,
                                                                     const model::BatchContext&) {
  const model::TensorBatch& in = inputs.at(0);
  const model::PoseSyncEncoderConfig& config = encoder_->config();
  // The port's type checked them, as in Process.
  std::vector<at::Tensor> feats;
  for (int64_t l = 0; l < config.cross.levels; ++l) feats.push_back(in.at("feat" + std::to_string(l)));
  const at::Tensor &intrinsics = in.at("intrinsics"), &sensor_to_ego = in.at("sensor_to_ego");
  const at::Tensor &ego_to_global = in.at("ego_to_global"), &bev_to_global = in.at("bev_to_global");
  model::TensorBatch out;
  out["bev"] = Encode(feats, intrinsics, sensor_to_ego, ego_to_global, bev_to_global);
  if (auto valid = in.find("frame_valid"); valid != in.end()) out.insert(*valid);
  return std::vector<model::TensorBatch>{std::move(out)};
}

TBP_REGISTER_NODE(PoseSyncNode);
TBP_REGISTER_MODEL_PART(PoseSyncNode, "encoder", BuildEncoder);

}  // namespace tbp::stages
