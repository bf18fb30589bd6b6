#include "data/labels/label_builder.h"

#include <ATen/ATen.h>

#include "data/labels/box_raster.h"
#include "data/labels/instance_targets.h"

namespace tbp::labels {
namespace {

at::Tensor FromMat(const cv::Mat& m) {
  return at::from_blob(const_cast<void*>(static_cast<const void*>(m.data)), {m.rows, m.cols}, at::kInt).clone();
}

// Warps an int map like a float map with nearest sampling (ids stay exact below 2^24).
at::Tensor WarpIds(const at::Tensor& ids, const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode) {
  return WarpBev(ids.to(at::kFloat).unsqueeze(0), motion, grid, mode, WarpSampling::kNearest)
      .squeeze(0)
      .round()
      .to(at::kInt);
}

}  // namespace

StatusOr<SampleLabels> BuildLabels(const std::vector<LabelFrame>& frames, int present, const LabelOptions& options) {
  TBP_RET_CHECK(present >= 0 && present < static_cast<int>(frames.size()),
                "present frame " << present << " outside a window of " << frames.size());
  TBP_RET_CHECK(options.grid.rows() > 0 && options.grid.cols() > 0, "empty BEV grid");
  const geometry::BevGrid& grid = options.grid;
  const int n = static_cast<int>(frames.size());

  InstanceIds ids;
  std::vector<at::Tensor> instance(n);
  for (int t = 0; t < n; ++t) {
    instance[t] = FromMat(RasterizeInstances(frames[t], grid, options.filter_invisible, &ids));
  }
  // Motion t -> t+1 for every frame but the last.
  std::vector<Pose6> motion(n, Pose6{0, 0, 0, 0, 0, 0});
  for (int t = 0; t + 1 < n; ++t) motion[t] = FutureEgoMotion(frames[t].ego_pose, &frames[t + 1].ego_pose);

  const int f = n - present;
  std::vector<at::Tensor> seg(f), inst(f), heat(f), offset(f), flow(f);
  for (int k = 0; k < f; ++k) {
    const int t = present + k;
    const Centres centres = InstanceCentres(instance[t]);
    inst[k] = instance[t];
    seg[k] = instance[t].gt(0).to(at::kByte);
    heat[k] = CentreHeatmap(instance[t], centres, options.centre_sigma).unsqueeze(0);
    offset[k] = OffsetTarget(instance[t], centres);
    if (t + 1 < n) {
      // Frame t+1 into frame t: the inverse of E_t, one step.
      const Pose6 back = MatrixToPose6(Pose6ToMatrix(motion[t]).inverse());
      flow[k] = FlowTarget(instance[t], centres, WarpIds(instance[t + 1], back, grid, options.warp));
    } else {
      flow[k] = at::full({2, grid.rows(), grid.cols()}, kIgnore, at::kFloat);
    }
  }
  // Future frames into the present frame.
  const std::vector<Pose6> to_present =
      FutureToPresent(std::vector<Pose6>(motion.begin() + present, motion.begin() + (n - 1)));
  for (int k = 1; k < f; ++k) {
    const Pose6& c = to_present[k - 1];
    inst[k] = WarpIds(inst[k], c, grid, options.warp);
    seg[k] = WarpIds(seg[k].to(at::kInt), c, grid, options.warp).to(at::kByte);
    heat[k] = WarpBev(heat[k], c, grid, options.warp, WarpSampling::kNearest);
    offset[k] = WarpBev(offset[k], c, grid, options.warp, WarpSampling::kNearest);
    flow[k] = WarpBev(flow[k], c, grid, options.warp, WarpSampling::kNearest);
  }
  SampleLabels out;
  out.segmentation = at::stack(seg);
  out.instance = at::stack(inst);
  out.centerness = at::stack(heat);
  out.offset = at::stack(offset);
  out.flow = at::stack(flow);
  return out;
}

}  // namespace tbp::labels
