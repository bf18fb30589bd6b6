#include "stages/labels/labels_node.h"

#include <filesystem>

#include "core/registry.h"
#include "data/labels/label_tensors.h"
#include "data/nuscenes/windows.h"
#include "geometry/bev_grid_options.h"
#include "proto/frame.pb.h"
#include "stages/common/port_binding.h"

namespace tbp::stages {

NodeContract LabelsNode::Contract() {
  return NodeContract("FIERY-protocol labels of each sample (segmentation, instance, HD map) for evaluation.")
      .Input(kSample, "tbp.SampleRef")
      .TensorOutput(kLabels, "gt_segmentation?: uint8[F, X, Y]; gt_instance?: int32[F, X, Y]; gt_hdmap?: any[C, X, Y]",
                    "all three, or none for a sample without a full window")
      .Options<LabelsNodeOptions>()
      .Binding<LabelsNodeOptions>([](const LabelsNodeOptions& o) {
        ContractBinding b;
        BindGrid(o.grid(), &b);
        return b;
      })
      .Unlimited();
}

Status LabelsNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<LabelsNodeOptions>();
  if (options_.dataroot().empty()) options_.set_dataroot(ctx.params().Get("dataroot"));
  if (options_.version().empty()) options_.set_version(ctx.params().Get("version", "v1.0-trainval"));
  TBP_RET_CHECK(!options_.dataroot().empty(), "no dataroot: set the node's dataroot option or --dataroot");
  options_.set_dataroot(std::filesystem::absolute(options_.dataroot()).string());
  TBP_ASSIGN_OR_RETURN(db_, nuscenes::Database::Load(options_.dataroot(), options_.version()));
  maps_ = std::make_unique<labels::MapCache>(options_.dataroot());
  label_options_.grid = geometry::BevGridFrom(options_.grid());
  const std::string grid_problem = geometry::GridProblem(label_options_.grid);
  TBP_RET_CHECK(grid_problem.empty(), "LabelsNodeOptions.grid: " << grid_problem);
  label_options_.warp =
      options_.warp() == LabelsNodeOptions::RIGID ? labels::WarpMode::kRigid : labels::WarpMode::kFieryExact;
  label_options_.filter_invisible = !options_.keep_invisible();
  return OkStatus();
}

Status LabelsNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kSample);
  const SampleRef* ref = in->MessageAs<SampleRef>();
  TBP_RET_CHECK(ref != nullptr, "input packet carries no tbp.SampleRef");
  const nuscenes::Row sample = db_->Find(nuscenes::Table::kSample, ref->sample_token());
  TBP_RET_CHECK(sample != nuscenes::kNoRow, "sample '" << ref->sample_token() << "' is not in " << options_.dataroot()
                                                       << "/" << options_.version());
  Packet out = ctx.NewPacket();
  out.message = in->message;
  nuscenes::WindowSpec spec;
  spec.past = options_.past_frames();
  spec.future = options_.future_frames();
  StatusOr<nuscenes::Window> window = nuscenes::WindowOf(*db_, sample, spec);
  if (!window.ok()) {
    if (window.status().code() == StatusCode::kFailedPrecondition) return ctx.Emit(kLabels, std::move(out));
    return window.status();
  }
  const auto frames = labels::WindowFrames(*db_, *window);
  const int present = static_cast<int>(window->past.size()) - 1;
  TBP_ASSIGN_OR_RETURN(labels::SampleLabelTensors l, labels::BuildLabelTensors(frames, present, label_options_));
  TBP_ASSIGN_OR_RETURN(auto map, maps_->ForSample(*db_, sample));
  out.Add("gt_segmentation", l.segmentation, "TXY");
  out.Add("gt_instance", l.instance, "TXY");
  out.Add("gt_hdmap", labels::RasterizeMapTensor(*map, frames[present].ego_pose, label_options_.grid), "CXY");
  return ctx.Emit(kLabels, std::move(out));
}

TBP_REGISTER_NODE(LabelsNode);

}  // namespace tbp::stages
