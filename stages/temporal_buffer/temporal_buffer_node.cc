#include "stages/temporal_buffer/temporal_buffer_node.h"

#include <ATen/ATen.h>

#include <cmath>
#include <map>

#include "core/registry.h"
#include "data/labels/bev_warp.h"
#include "data/labels/ego_motion.h"
#include "geometry/bev_grid_options.h"
#include "geometry/matrix_tensor.h"
#include "geometry/rigid_transform.h"
#include "proto/frame.pb.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {
namespace {

// Names the buffer adds to each POSESYNC frame packet; an input must not carry them.
constexpr const char* kBevToGlobal = "bev_to_global";
constexpr const char* kFrameValid = "frame_valid";
constexpr const char* kFrameOffset = "frame_offset";

}  // namespace

NodeContract TemporalBufferNode::Contract() {
  return NodeContract(
             "Keeps the last T+1 frames of the scene and emits the window per sample "
             "(POSESYNC: a fan-out of frame packets; WARP: past BEVs warped to the present).")
      .TensorInput(kFrame, "", "one frame: FPN features + calibration (POSESYNC) or bev [C, X, Y] (WARP)")
      .TensorOutput(kWindow, "...FRAME; bev_to_global: float64[4, 4]; frame_valid: uint8[]; frame_offset: int64[]",
                    "POSESYNC: T+1 frame packets, oldest first; WARP: bev [T+1, C, X, Y]")
      .Options<TemporalBufferOptions>()
      .Binding<TemporalBufferOptions>([](const TemporalBufferOptions& o) {
        ContractBinding b{{{"T+1", o.frames()}}, {}};
        if (o.mode() == TemporalBufferOptions::WARP) {
          BindGrid(o.grid(), &b);
          b.ports[kFrame] = "bev: compute[C, X, Y]";
          b.ports[kWindow] = "bev: compute[T+1, C, X, Y]; frame_valid: uint8[T+1]; bev_to_global: float64[4, 4]";
        }
        return b;
      })
      .Ordered();
}

Status TemporalBufferNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<TemporalBufferOptions>();
  TBP_RET_CHECK(options_.frames() >= 1, "frames (T+1) must be >= 1, got " << options_.frames());
  if (options_.mode() == TemporalBufferOptions::WARP) {
    const BevGridOptions& g = options_.grid();
    TBP_RET_CHECK(g.resolution() > 0 && g.x_max() > g.x_min() && g.y_max() > g.y_min(),
                  "grid needs positive resolution and max > min");
    // labels::WarpBev rotates in normalised grid coordinates about the grid centre, which is
    // the metric rotation about the ego only for a square grid centred on it.
    const double eps = 1e-9 * (g.x_max() - g.x_min());
    TBP_RET_CHECK(std::abs(g.x_min() + g.x_max()) < eps && std::abs(g.y_min() + g.y_max()) < eps &&
                      std::abs((g.x_max() - g.x_min()) - (g.y_max() - g.y_min())) < eps,
                  "WARP mode needs a square grid centred on the ego (x_min = -x_max = y_min = -y_max)");
    grid_ = geometry::BevGridFrom(g);
  }
  window_ = FrameWindow<CachedFrame>(options_.frames());
  return OkStatus();
}

Status TemporalBufferNode::Reset() {
  window_.Clear();
  return OkStatus();
}

Status TemporalBufferNode::Close(CloseContext&) {
  window_.Clear();  // drop the cached tensors with the run
  return OkStatus();
}

Status TemporalBufferNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kFrame);
  const SampleRef* ref = in->MessageAs<SampleRef>();
  TBP_RET_CHECK(ref != nullptr,
                "FRAME packet carries no tbp.SampleRef message (keep `out.message = "
                "in->message` upstream, e.g. through GatherNode)");
  TBP_ASSIGN_OR_RETURN(Eigen::Matrix4d pose, geometry::BevFrameToGlobal(ref->lidar_ego_to_global(),
                                                                        StrCat() << "sample '" << ref->sample_token()
                                                                                 << "' lidar_ego_to_global"));
  if (options_.mode() != TemporalBufferOptions::WARP) {  // WARP: the port's type checked 'bev'
    for (const char* name : {kBevToGlobal, kFrameValid, kFrameOffset}) {
      TBP_RET_CHECK(in->Find(name) == nullptr,
                    "FRAME packet already has a tensor '" << name << "', which the buffer adds");
    }
  }
  // The buffer's own adjacency check backs up the runtime's Reset: a sample that failed
  // upstream never reaches Process, so the next one arrives with a gap and restarts.
  const Window window = window_.Push({ref->scene_token(), ref->index_in_scene()}, CachedFrame{in, pose});
  return options_.mode() == TemporalBufferOptions::WARP ? EmitWarp(ctx, in, window) : EmitPoseSync(ctx, in, window);
}

Status TemporalBufferNode::EmitPoseSync(ProcessContext& ctx, const PacketPtr& present, const Window& window) {
  // One tensor for all parts: every frame is projected into the present grid.
  const at::Tensor bev_to_global = geometry::Matrix4dToTensor(window.back().frame.bev_to_global);
  for (int s = 0; s < static_cast<int>(window.size()); ++s) {
    const WindowSlot<CachedFrame>& slot = window[s];
    Packet out = ctx.NewPacket();
    out.message = present->message;  // meta and SampleRef stay the present's
    for (const NamedTensor& t : slot.frame.packet->tensors) {
      NamedTensor entry = t;  // the spec is copied, the tensor handle shared
      entry.spec.set_frame_index(s);
      out.Add(std::move(entry));
    }
    auto add = [&](const char* name, at::Tensor tensor) {
      out.Add(name, std::move(tensor));
      out.tensors.back().spec.set_frame_index(s);
    };
    add(kBevToGlobal, bev_to_global);
    add(kFrameValid, at::scalar_tensor(slot.valid ? 1 : 0, at::kByte));
    add(kFrameOffset, at::scalar_tensor(static_cast<int64_t>(slot.offset), at::kLong));
    TBP_RETURN_IF_ERROR(ctx.Emit(kWindow, std::move(out)));
  }
  return OkStatus();
}

Status TemporalBufferNode::EmitWarp(ProcessContext& ctx, const PacketPtr& present, const Window& window) {
  const Eigen::Matrix4d& g_present = window.back().frame.bev_to_global;
  const Eigen::Matrix4d present_inv = g_present.inverse();
  const at::Tensor present_bev = present->Find("bev")->tensor;
  // A repeated slot holds the same frame as the oldest real one: warp each frame once.
  std::map<const Packet*, at::Tensor> warped;
  std::vector<at::Tensor> maps;
  at::Tensor valid = at::empty({static_cast<int64_t>(window.size())}, at::kByte);
  for (size_t s = 0; s < window.size(); ++s) {
    const CachedFrame& f = window[s].frame;
    valid.data_ptr<uint8_t>()[s] = window[s].valid ? 1 : 0;
    if (f.packet == present) {
      maps.push_back(present_bev);  // the present frame is the target: no resampling
      continue;
    }
    auto it = warped.find(f.packet.get());
    if (it == warped.end()) {
      const at::Tensor past = f.packet->Find("bev")->tensor;
      TBP_RET_CHECK(past.size(0) == present_bev.size(0), "'bev' has " << past.size(0)
                                                                      << " channels in a past frame but "
                                                                      << present_bev.size(0) << " in the present");
      it = warped.emplace(f.packet.get(), WarpToPresent(past, f.bev_to_global, present_inv)).first;
    }
    maps.push_back(it->second);
  }
  Packet out = ctx.NewPacket();
  out.message = present->message;
  out.Add("bev", at::stack(maps, 0), "TCXY");
  out.Add(kFrameValid, valid, "T");
  out.Add(kBevToGlobal, geometry::Matrix4dToTensor(g_present));
  return ctx.Emit(kWindow, std::move(out));
}

at::Tensor TemporalBufferNode::WarpToPresent(const at::Tensor& bev, const Eigen::Matrix4d& past_bev_to_global,
                                             const Eigen::Matrix4d& present_inv) const {
  const labels::WarpSampling sampling = options_.sampling() == TemporalBufferOptions::NEAREST
                                            ? labels::WarpSampling::kNearest
                                            : labels::WarpSampling::kBilinear;
  // Maps past-frame points into the present frame: p_present = inv(G_present) G_past p_past.
  const labels::Pose6 motion = labels::MatrixToPose6(present_inv * past_bev_to_global);
  return labels::WarpBev(bev, motion, grid_, labels::WarpMode::kRigid, sampling);
}

StatusOr<std::vector<model::TensorBatch>> TemporalBufferNode::ForwardBatch(
    const std::vector<model::TensorBatch>& inputs, const model::BatchContext& context) {
  TBP_RET_CHECK(context.frames() == options_.frames(),
                "the batch holds windows of " << context.frames() << " frames, the buffer keeps " << options_.frames());
  const model::TensorBatch& in = inputs.at(0);
  const int64_t b = context.batch(), f = context.frames();
  const at::Tensor frames = at::arange(f, at::kLong).view({1, f});
  at::Tensor valid = at::ones({b, f}, at::kByte);
  if (options_.mode() == TemporalBufferOptions::WARP) {
    TBP_ASSIGN_OR_RETURN(model::TensorBatch out, WarpBatch(in, context));
    out[kFrameValid] = valid;
    return std::vector<model::TensorBatch>{std::move(out)};
  }
  for (const char* name : {kBevToGlobal, kFrameValid, kFrameOffset}) {
    TBP_RET_CHECK(in.count(name) == 0,
                  "input " << kFrame << " already has a tensor '" << name << "', which the buffer adds");
  }
  model::TensorBatch out = in;
  const at::Tensor present = context.frame_bev_to_global.select(1, f - 1);  // [B, 4, 4]
  out[kBevToGlobal] = present.unsqueeze(1).expand({b, f, 4, 4});
  out[kFrameValid] = valid;
  out[kFrameOffset] = (frames - (f - 1)).expand({b, f});
  return std::vector<model::TensorBatch>{std::move(out)};
}

StatusOr<model::TensorBatch> TemporalBufferNode::WarpBatch(const model::TensorBatch& in,
                                                           const model::BatchContext& context) const {
  const int64_t b = context.batch(), f = context.frames();
  // The port's type checked bev's [C, X, Y] (the grid's); its leading axes must be the batch's.
  const at::Tensor& bev = in.at("bev");
  TBP_RET_CHECK(bev.dim() == 5 && bev.size(0) == b && bev.size(1) == f,
                "input " << kFrame << ": 'bev' must be [" << b << ", " << f << ", C, X, Y] (the batch's windows), got "
                         << bev.sizes());
  std::vector<at::Tensor> samples;
  for (int64_t i = 0; i < b; ++i) {
    const Eigen::Matrix4d present_inv = geometry::TensorToMatrix4d(context.frame_bev_to_global[i][f - 1]).inverse();
    std::vector<at::Tensor> maps;
    for (int64_t t = 0; t + 1 < f; ++t) {
      maps.push_back(
          WarpToPresent(bev[i][t], geometry::TensorToMatrix4d(context.frame_bev_to_global[i][t]), present_inv));
    }
    maps.push_back(bev[i][f - 1]);  // the present frame is the target: no resampling
    samples.push_back(at::stack(maps, 0));
  }
  model::TensorBatch out;
  out["bev"] = at::stack(samples, 0);
  out[kBevToGlobal] = context.frame_bev_to_global.select(1, f - 1);
  return out;
}

TBP_REGISTER_NODE(TemporalBufferNode);

}  // namespace tbp::stages
