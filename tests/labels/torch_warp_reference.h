// An independent reference for the labels' warp into the present frame: each future frame's
// instance map rasterised in its own frame and warped with LibTorch's grid_sample (WarpBev,
// nearest), with the ego motions composed as FutureToPresent composes them. This is how the
// labels were made before their warp was written without LibTorch.
#pragma once

#include <ATen/ATen.h>

#include <vector>

#include "data/labels/bev_warp.h"
#include "data/labels/box_raster.h"
#include "data/labels/ego_motion.h"
#include "data/labels/label_builder.h"

namespace tbp::labels::testing {

// Instance maps [F, rows, cols] of frames present .. end, in the present frame.
inline at::Tensor TorchWarpedInstances(const std::vector<LabelFrame>& frames, int present,
                                       const LabelOptions& options) {
  const int n = static_cast<int>(frames.size());
  InstanceIds ids;
  std::vector<cv::Mat> own(n);
  for (int t = 0; t < n; ++t) own[t] = RasterizeInstances(frames[t], options.grid, options.filter_invisible, &ids);
  std::vector<Pose6> motions;
  for (int t = present; t + 1 < n; ++t) motions.push_back(FutureEgoMotion(frames[t].ego_pose, &frames[t + 1].ego_pose));
  const std::vector<Pose6> to_present = FutureToPresent(motions);
  std::vector<at::Tensor> out;
  for (int k = 0; present + k < n; ++k) {
    const cv::Mat& m = own[present + k];
    const at::Tensor frame = at::from_blob(m.data, {1, m.rows, m.cols}, at::kInt).clone();
    if (k == 0) {
      out.push_back(frame[0]);
      continue;
    }
    out.push_back(
        WarpBev(frame.to(at::kFloat), to_present[k - 1], options.grid, options.warp, WarpSampling::kNearest)[0]
            .round()
            .to(at::kInt));
  }
  return at::stack(out);
}

}  // namespace tbp::labels::testing
