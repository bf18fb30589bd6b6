#include "eval/visualize/bev_render.h"

#include <ATen/ATen.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <stdexcept>

namespace tbp::visualize {
namespace {

// Saturated, mid-dark colours (BGR) that stay apart from the greys of the map and, faded
// toward white, still read as the same hue.
constexpr std::array<std::array<uint8_t, 3>, 12> kPalette = {{
    {200, 80, 30},    // blue
    {40, 120, 230},   // orange
    {60, 160, 40},    // green
    {60, 40, 190},    // red
    {170, 60, 140},   // purple
    {60, 90, 140},    // brown
    {170, 100, 230},  // pink
    {160, 150, 20},   // teal
    {30, 170, 190},   // olive
    {130, 40, 60},    // indigo
    {20, 190, 250},   // amber
    {110, 170, 90},   // sage
}};

// Labels mark cells without a regression target with 255 (data/labels/instance_targets.h).
constexpr float kIgnoreFlow = 255.0f;

cv::Vec3b Blend(const cv::Vec3b& from, const cv::Vec3b& to, double a) {
  cv::Vec3b out;
  for (int c = 0; c < 3; ++c) out[c] = cv::saturate_cast<uint8_t>(std::lround(from[c] * (1.0 - a) + to[c] * a));
  return out;
}

void Require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("RenderBev: " + what);
}

// Every grid cell becomes a cell_pixels square; exact for any integer factor.
cv::Mat Upscale(const cv::Mat& cells, int k) {
  if (k == 1) return cells.clone();
  cv::Mat out(cells.rows * k, cells.cols * k, CV_8UC3);
  for (int r = 0; r < out.rows; ++r) {
    const cv::Vec3b* src = cells.ptr<cv::Vec3b>(r / k);
    cv::Vec3b* dst = out.ptr<cv::Vec3b>(r);
    for (int c = 0; c < out.cols; ++c) dst[c] = src[c / k];
  }
  return out;
}

void PaintMap(const at::Tensor& hdmap, cv::Mat& cells) {
  const int64_t X = cells.rows, Y = cells.cols;
  Require(hdmap.dim() == 3 && hdmap.size(0) >= 2 && hdmap.size(1) == X && hdmap.size(2) == Y,
          "hdmap must be [2,X,Y] on the instance map's grid");
  at::Tensor map = hdmap.is_floating_point() ? hdmap.to(at::kFloat).clamp(0, 1) : hdmap.ne(0).to(at::kFloat);
  map = map.cpu().contiguous();
  const auto m = map.accessor<float, 3>();
  const cv::Vec3b layer_colour[2] = {kDrivable, kLane};
  for (int layer = 0; layer < 2; ++layer) {
    for (int64_t i = 0; i < X; ++i) {
      for (int64_t j = 0; j < Y; ++j) {
        const float a = m[layer][i][j];
        if (a <= 0) continue;
        cv::Vec3b& px = cells.at<cv::Vec3b>(X - 1 - i, Y - 1 - j);
        px = Blend(px, layer_colour[layer], a);
      }
    }
  }
}

struct InstanceStats {
  double rows = 0, cols = 0, flow_rows = 0, flow_cols = 0;
  int64_t cells = 0, flow_cells = 0;
};

void DrawFlowArrows(const at::TensorAccessor<int64_t, 3>& inst, const at::Tensor& flow, int cp, cv::Mat& out) {
  const int64_t T = inst.size(0), X = inst.size(1), Y = inst.size(2);
  Require(flow.dim() == 4 && flow.size(0) == T && flow.size(1) == 2 && flow.size(2) == X && flow.size(3) == Y,
          "flow must be [T,2,X,Y] on the instance map's grid");
  const at::Tensor f = flow.to(at::kFloat).cpu().contiguous();
  const auto fa = f.accessor<float, 4>();
  for (int64_t t = 0; t < T; ++t) {
    std::map<int64_t, InstanceStats> stats;
    for (int64_t i = 0; i < X; ++i) {
      for (int64_t j = 0; j < Y; ++j) {
        const int64_t id = inst[t][i][j];
        if (id <= 0) continue;
        InstanceStats& s = stats[id];
        s.rows += i, s.cols += j, ++s.cells;
        const float fr = fa[t][0][i][j], fc = fa[t][1][i][j];
        if (std::isfinite(fr) && std::isfinite(fc) && std::abs(fr) < kIgnoreFlow && std::abs(fc) < kIgnoreFlow) {
          s.flow_rows += fr, s.flow_cols += fc, ++s.flow_cells;
        }
      }
    }
    for (const auto& [id, s] : stats) {
      if (s.flow_cells == 0) continue;
      const double fr = s.flow_rows / s.flow_cells, fc = s.flow_cols / s.flow_cells;
      if (std::hypot(fr, fc) < 0.5) continue;  // under half a cell: an arrow would be a dot
      // Picture x = column, y = row; both grid axes are flipped, so are the flow components.
      const double x0 = (Y - 1 - s.cols / s.cells + 0.5) * cp, y0 = (X - 1 - s.rows / s.cells + 0.5) * cp;
      const double x1 = x0 - fc * cp, y1 = y0 - fr * cp;
      constexpr int kShift = 4;  // sub-pixel end points
      auto fixed = [](double v) { return static_cast<int>(std::lround(v * (1 << kShift))); };
      const cv::Vec3b c = InstanceColour(id);
      cv::arrowedLine(out, {fixed(x0), fixed(y0)}, {fixed(x1), fixed(y1)}, cv::Scalar(c[0] / 2, c[1] / 2, c[2] / 2),
                      std::max(1, cp / 3), cv::LINE_8, kShift, 0.3);
    }
  }
}

void DrawEgo(const BevRenderOptions& o, cv::Mat& out) {
  const double px_per_m = o.cell_pixels / o.resolution_m;
  const double cx = out.cols / 2.0, cy = out.rows / 2.0;
  const double half_l = 0.5 * o.ego_length_m * px_per_m, half_w = 0.5 * o.ego_width_m * px_per_m;
  int x0 = static_cast<int>(std::lround(cx - half_w)), x1 = static_cast<int>(std::lround(cx + half_w));
  int y0 = static_cast<int>(std::lround(cy - half_l)), y1 = static_cast<int>(std::lround(cy + half_l));
  x1 = std::max(x1, x0 + 1), y1 = std::max(y1, y0 + 2);  // always visible, front and body
  const int yf = std::clamp(static_cast<int>(std::lround(y0 + o.ego_front_fraction * (y1 - y0))), y0 + 1, y1 - 1);
  const cv::Rect image(0, 0, out.cols, out.rows);
  const cv::Rect body = cv::Rect(x0, yf, x1 - x0, y1 - yf) & image;
  const cv::Rect front = cv::Rect(x0, y0, x1 - x0, yf - y0) & image;
  if (!body.empty()) out(body).setTo(cv::Scalar(kEgoBody[0], kEgoBody[1], kEgoBody[2]));
  if (!front.empty()) out(front).setTo(cv::Scalar(kEgoFront[0], kEgoFront[1], kEgoFront[2]));
}

}  // namespace

cv::Vec3b InstanceColour(int64_t id) {
  // Fibonacci hashing: consecutive ids land far apart in the palette.
  uint64_t h = static_cast<uint64_t>(id) * 0x9E3779B97F4A7C15ull;
  h ^= h >> 29;
  const auto& c = kPalette[h % kPalette.size()];
  return {c[0], c[1], c[2]};
}

double FadeAlpha(int t, int frames, double future_fade) { return frames <= 1 ? 0.0 : future_fade * t / (frames - 1); }

cv::Vec3b FadeTowardWhite(const cv::Vec3b& colour, double alpha) {
  return Blend(colour, cv::Vec3b(255, 255, 255), alpha);
}

cv::Mat RenderBev(const at::Tensor& instance, const at::Tensor& hdmap, const at::Tensor& flow,
                  const BevRenderOptions& options) {
  Require(options.cell_pixels >= 1, "cell_pixels must be >= 1");
  Require(options.resolution_m > 0, "resolution_m must be positive");
  Require(instance.defined() && (instance.dim() == 2 || instance.dim() == 3), "instance must be [T,X,Y] or [X,Y]");
  Require(!instance.is_floating_point() && !instance.is_complex(), "instance ids must be integers");
  const at::Tensor inst = (instance.dim() == 2 ? instance.unsqueeze(0) : instance).to(at::kLong).cpu().contiguous();
  const auto ia = inst.accessor<int64_t, 3>();
  const int64_t T = inst.size(0), X = inst.size(1), Y = inst.size(2);
  Require(X > 0 && Y > 0, "empty grid");

  cv::Mat cells(static_cast<int>(X), static_cast<int>(Y), CV_8UC3,
                cv::Scalar(kBackground[0], kBackground[1], kBackground[2]));
  if (hdmap.defined()) PaintMap(hdmap, cells);
  // Later frames first, so that the present ends up on top where instances overlap.
  for (int64_t t = T - 1; t >= 0; --t) {
    const double alpha = FadeAlpha(static_cast<int>(t), static_cast<int>(T), options.future_fade);
    for (int64_t i = 0; i < X; ++i) {
      for (int64_t j = 0; j < Y; ++j) {
        const int64_t id = ia[t][i][j];
        if (id > 0) cells.at<cv::Vec3b>(X - 1 - i, Y - 1 - j) = FadeTowardWhite(InstanceColour(id), alpha);
      }
    }
  }
  cv::Mat out = Upscale(cells, options.cell_pixels);
  if (options.flow_arrows && flow.defined()) DrawFlowArrows(ia, flow, options.cell_pixels, out);
  if (options.draw_ego) DrawEgo(options, out);
  return out;
}

cv::Mat BlankPanel(int rows, int cols, const std::string& text) {
  cv::Mat panel(rows, cols, CV_8UC3, cv::Scalar(kBackground[0], kBackground[1], kBackground[2]));
  int baseline = 0;
  const double scale = 0.5;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
  cv::putText(panel, text, {(cols - size.width) / 2, (rows + size.height) / 2}, cv::FONT_HERSHEY_SIMPLEX, scale,
              cv::Scalar(110, 110, 110), 1, cv::LINE_AA);
  return panel;
}

}  // namespace tbp::visualize
