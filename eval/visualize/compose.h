// One sample's picture: the six cameras next to the ground-truth and predicted BEV.
//
// Layout (pixels; B = the BEV panels' size, gt_bev's, or pred_bev's when there is no GT):
//   +--------------------------------------------------------------+  kTitleHeight: title
//   | FRONT_LEFT | FRONT | FRONT_RIGHT |  label   |     label       |  kLabelHeight: "ground
//   |            |       |             | gt_bev   |   pred_bev      |  truth" / "prediction"
//   | BACK_LEFT  | BACK  | BACK_RIGHT  |  (B)     |   (B)           |  B.height
//   +--------------------------------------------------------------+
//   panel height H = kLabelHeight + B.height; camera tile height h = H / 2 (integer), tile
//   width w = round(h * aspect) with the aspect (width / height) of the first non-empty
//   camera image (16:9 when there is none). Picture: (3 w + 2 B.width) x (kTitleHeight + H).
//   The front row is seen as through the windscreen (left camera on the left), the back row
//   as the rear cameras' own images, unflipped, ordered left to right like the front row.
// Inputs: `cameras` in the project's camera order (data/nuscenes/channels.h: FRONT,
// FRONT_RIGHT, BACK_RIGHT, BACK, BACK_LEFT, FRONT_LEFT), BGR; an empty or absent image is a
// grey tile reading "missing". An empty gt_bev becomes a blank "no ground truth" panel; a
// pred_bev of another size is resized (nearest) to B. Each tile carries its channel name.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace tbp::visualize {

inline constexpr int kTitleHeight = 28;
inline constexpr int kLabelHeight = 22;

// Where camera i (kCameraChannels order) goes: {row 0 = front / 1 = back, column 0..2}.
struct TileSlot {
  int row, col;
};
TileSlot CameraSlot(int camera);

// Throws std::invalid_argument when pred_bev is empty.
cv::Mat ComposeSample(const std::vector<cv::Mat>& cameras, const cv::Mat& gt_bev, const cv::Mat& pred_bev,
                      const std::string& title);

}  // namespace tbp::visualize
