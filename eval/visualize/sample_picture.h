// A sample's picture from its folders: what `tbp visualize` and `tbp eval`'s picture option
// share, so both draw the same thing.
//
// Folders are those of `tbp labels` (ground truth) or of post-processed predictions:
//   instance.npy integer [T,X,Y] (required), hdmap.npy [2,X,Y] uint8 or float, flow.npy
//   float [T,2,X,Y] (both optional).
// A folder with the raw outputs of `tbp run` (segmentation.npy, centerness.npy, offset.npy)
// but no instance.npy has no instance ids yet: ReadBevFolder says so, so callers can skip
// the sample with that reason.
#pragma once

#include <ATen/core/Tensor.h>

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/status.h"
#include "eval/visualize/bev_render.h"

namespace tbp::visualize {

struct BevSample {
  at::Tensor instance;  // [T,X,Y]
  at::Tensor hdmap;     // [2,X,Y] or undefined
  at::Tensor flow;      // [T,2,X,Y] or undefined
};

// NotFound when `dir` or its instance.npy is missing (naming raw model outputs when those
// are there); InvalidArgument when a file's shape does not fit the instance map; the read
// error of a corrupt file. flow.npy is read only when `with_flow`.
StatusOr<BevSample> ReadBevFolder(const std::string& dir, bool with_flow);

// ComposeSample of the cameras, the GT panel (or "no ground truth") and the prediction
// panel. The prediction panel shows the predicted HD map, or the GT's when the prediction
// has none, so the map is always underneath.
cv::Mat RenderSamplePicture(const std::vector<cv::Mat>& cameras, const std::optional<BevSample>& gt,
                            const BevSample& pred, const std::string& title, const BevRenderOptions& options);

}  // namespace tbp::visualize
