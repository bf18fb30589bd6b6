#include "eval/visualize/sample_picture.h"

#include <ATen/ATen.h>

#include <filesystem>

#include "core/npy_tensor.h"
#include "eval/visualize/compose.h"

namespace tbp::visualize {
namespace {
namespace fs = std::filesystem;

std::string ShapeOf(const at::Tensor& t) {
  StrCat s;
  s << "[";
  for (int64_t d = 0; d < t.dim(); ++d) s << (d ? "," : "") << t.size(d);
  s << "]";
  return s;
}

}  // namespace

StatusOr<BevSample> ReadBevFolder(const std::string& dir, bool with_flow) {
  const fs::path root(dir);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return NotFoundError("no folder " + dir);
  if (!fs::exists(root / "instance.npy", ec)) {
    if (fs::exists(root / "segmentation.npy", ec) || fs::exists(root / "centerness.npy", ec)) {
      return NotFoundError("only raw model outputs in " + dir +
                           " (segmentation/centerness/offset.npy, no instance.npy): run the post-processing first");
    }
    return NotFoundError("no instance.npy in " + dir);
  }
  BevSample s;
  TBP_ASSIGN_OR_RETURN(s.instance, ReadNpy((root / "instance.npy").string()));
  if (s.instance.dim() != 3 || s.instance.is_floating_point()) {
    return InvalidArgumentError(StrCat() << (root / "instance.npy").string() << ": expected integer [T,X,Y], got "
                                         << ShapeOf(s.instance) << " " << s.instance.scalar_type());
  }
  const int64_t T = s.instance.size(0), X = s.instance.size(1), Y = s.instance.size(2);
  if (fs::exists(root / "hdmap.npy", ec)) {
    TBP_ASSIGN_OR_RETURN(s.hdmap, ReadNpy((root / "hdmap.npy").string()));
    if (s.hdmap.dim() != 3 || s.hdmap.size(0) != 2 || s.hdmap.size(1) != X || s.hdmap.size(2) != Y) {
      return InvalidArgumentError(StrCat() << (root / "hdmap.npy").string() << ": expected [2," << X << "," << Y
                                           << "], got " << ShapeOf(s.hdmap));
    }
  }
  if (with_flow && fs::exists(root / "flow.npy", ec)) {
    TBP_ASSIGN_OR_RETURN(s.flow, ReadNpy((root / "flow.npy").string()));
    if (s.flow.dim() != 4 || s.flow.size(0) != T || s.flow.size(1) != 2 || s.flow.size(2) != X || s.flow.size(3) != Y) {
      return InvalidArgumentError(StrCat() << (root / "flow.npy").string() << ": expected [" << T << ",2," << X << ","
                                           << Y << "], got " << ShapeOf(s.flow));
    }
  }
  return s;
}

cv::Mat RenderSamplePicture(const std::vector<cv::Mat>& cameras, const std::optional<BevSample>& gt,
                            const BevSample& pred, const std::string& title, const BevRenderOptions& options) {
  cv::Mat gt_panel;
  if (gt) gt_panel = RenderBev(gt->instance, gt->hdmap, gt->flow, options);
  at::Tensor pred_map = pred.hdmap;
  // The GT map only fits under the prediction when both are on the same grid.
  if (!pred_map.defined() && gt && gt->hdmap.defined() && gt->instance.size(1) == pred.instance.size(1) &&
      gt->instance.size(2) == pred.instance.size(2)) {
    pred_map = gt->hdmap;
  }
  const cv::Mat pred_panel = RenderBev(pred.instance, pred_map, pred.flow, options);
  return ComposeSample(cameras, gt_panel, pred_panel, title);
}

}  // namespace tbp::visualize
