#include "eval/visualize/compose.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <stdexcept>

#include "data/nuscenes/channels.h"
#include "eval/visualize/bev_render.h"

namespace tbp::visualize {
namespace {

const cv::Scalar kText(40, 40, 40);
const cv::Scalar kBand(245, 245, 245);

void Label(cv::Mat& band, const std::string& text, double scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
  cv::putText(band, text, {6, (band.rows + size.height) / 2}, cv::FONT_HERSHEY_SIMPLEX, scale, kText, 1, cv::LINE_AA);
}

cv::Mat CameraTile(const cv::Mat& image, cv::Size tile, std::string_view channel) {
  cv::Mat out;
  if (image.empty()) {
    out = cv::Mat(tile, CV_8UC3, cv::Scalar(128, 128, 128));
    int baseline = 0;
    const cv::Size size = cv::getTextSize("missing", cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &baseline);
    cv::putText(out, "missing", {(tile.width - size.width) / 2, (tile.height + size.height) / 2},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  } else {
    cv::Mat bgr = image;
    if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
    if (image.channels() == 4) cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
    cv::resize(bgr, out, tile, 0, 0, cv::INTER_AREA);
  }
  // The channel name in a corner, white on a dark outline so it reads on any image.
  const std::string name(channel.substr(channel.rfind("CAM_") == 0 ? 4 : 0));
  const cv::Point at(4, 14);
  cv::putText(out, name, at, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(out, name, at, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return out;
}

}  // namespace

TileSlot CameraSlot(int camera) {
  // kCameraChannels: FRONT, FRONT_RIGHT, BACK_RIGHT, BACK, BACK_LEFT, FRONT_LEFT.
  static constexpr TileSlot kSlots[nuscenes::kNumCameras] = {{0, 1}, {0, 2}, {1, 2}, {1, 1}, {1, 0}, {0, 0}};
  if (camera < 0 || camera >= nuscenes::kNumCameras)
    throw std::invalid_argument("CameraSlot: no camera " + std::to_string(camera));
  return kSlots[camera];
}

cv::Mat ComposeSample(const std::vector<cv::Mat>& cameras, const cv::Mat& gt_bev, const cv::Mat& pred_bev,
                      const std::string& title) {
  if (pred_bev.empty()) throw std::invalid_argument("ComposeSample: empty prediction panel");
  for (const cv::Mat* m : {&gt_bev, &pred_bev}) {
    if (!m->empty() && m->type() != CV_8UC3) throw std::invalid_argument("ComposeSample: BEV panels must be CV_8UC3");
  }
  const cv::Size bev = gt_bev.empty() ? pred_bev.size() : gt_bev.size();
  const int panel_h = kLabelHeight + bev.height;
  const int tile_h = panel_h / 2;
  double aspect = 16.0 / 9.0;
  for (const cv::Mat& c : cameras) {
    if (!c.empty()) {
      aspect = static_cast<double>(c.cols) / c.rows;
      break;
    }
  }
  const int tile_w = std::max(1, static_cast<int>(std::lround(tile_h * aspect)));
  const int cams_w = 3 * tile_w;
  cv::Mat out(kTitleHeight + panel_h, cams_w + 2 * bev.width, CV_8UC3, kBand);

  cv::Mat title_band = out(cv::Rect(0, 0, out.cols, kTitleHeight));
  Label(title_band, title, 0.55);
  for (int i = 0; i < nuscenes::kNumCameras; ++i) {
    const TileSlot slot = CameraSlot(i);
    const cv::Mat image = i < static_cast<int>(cameras.size()) ? cameras[i] : cv::Mat();
    CameraTile(image, {tile_w, tile_h}, nuscenes::kCameraChannels[i])
        .copyTo(out(cv::Rect(slot.col * tile_w, kTitleHeight + slot.row * tile_h, tile_w, tile_h)));
  }

  const cv::Mat gt = gt_bev.empty() ? BlankPanel(bev.height, bev.width, "no ground truth") : gt_bev;
  cv::Mat pred = pred_bev;
  if (pred.size() != bev) cv::resize(pred_bev, pred, bev, 0, 0, cv::INTER_NEAREST);
  const struct {
    const cv::Mat& panel;
    const char* label;
  } panels[2] = {{gt, "ground truth"}, {pred, "prediction"}};
  for (int k = 0; k < 2; ++k) {
    const int x = cams_w + k * bev.width;
    cv::Mat band = out(cv::Rect(x, kTitleHeight, bev.width, kLabelHeight));
    Label(band, panels[k].label, 0.5);
    panels[k].panel.copyTo(out(cv::Rect(x, kTitleHeight + kLabelHeight, bev.width, bev.height)));
  }
  return out;
}

}  // namespace tbp::visualize
