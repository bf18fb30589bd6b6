// BEV pictures of instance maps: tensors in, a BGR cv::Mat out, no graph.
//
// Orientation (docs/evaluation.md Conventions: "Visualisation flips both axes; the data does
// not"): grid row i is forward x with row 0 = x_min = behind, column j is left y with column
// 0 = y_min = right. The picture shows forward UP and left LEFT, so grid cell (i, j) lands on
// picture cell (X-1-i, Y-1-j), each cell a cell_pixels x cell_pixels square.
//
// Layers, bottom to top:
//   1. background kBackground (white);
//   2. HD map: drivable area (channel 0) then lane (channel 1), each blended from what is
//      below toward its colour by the channel's value in [0, 1] (uint8 maps: any non-zero
//      value counts as 1; float maps are clamped to [0, 1], so a model's soft map shows its
//      confidence);
//   3. instances, t = T-1 down to 0, so the present is painted last and lies on top. Id k > 0
//      gets InstanceColour(k) (a hash of the id into a palette: the same id has the same hue
//      in every frame and in every picture), faded toward white by FadeAlpha(t, T): the
//      present in full colour, the last future frame lightest. Id <= 0 is background;
//   4. optional flow arrows (flow [T,2,X,Y], pixels, channel 0 = rows/forward, 1 = cols/left,
//      the displacement from frame t to t+1): one per instance and frame, from the instance's
//      mean cell to mean cell + its mean flow (flow values >= 255 in magnitude are the labels'
//      ignore value and are left out), in the instance's colour darkened by half;
//   5. the ego vehicle: a kEgoBody box of ego_length_m x ego_width_m centred on the grid
//      centre (the LIDAR_TOP origin; the nuScenes ego, a Renault Zoe, by default), long side
//      vertical, with its front ego_front_fraction in kEgoFront, so it visibly faces up.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace tbp::visualize {

// BGR colours of the picture (the test reads them back from a PNG).
inline const cv::Vec3b kBackground{255, 255, 255};
inline const cv::Vec3b kDrivable{226, 226, 226};
inline const cv::Vec3b kLane{176, 190, 200};
inline const cv::Vec3b kEgoBody{50, 50, 50};
inline const cv::Vec3b kEgoFront{40, 40, 220};

struct BevRenderOptions {
  int cell_pixels = 2;        // picture pixels per grid cell (>= 1)
  double resolution_m = 0.5;  // metres per cell, sizes the ego box
  bool draw_ego = true;
  bool flow_arrows = false;     // needs a defined flow tensor
  double future_fade = 0.65;    // blend toward white of the last frame, in [0, 1]
  double ego_length_m = 4.084;  // nuScenes ego (Renault Zoe)
  double ego_width_m = 1.73;
  double ego_front_fraction = 0.25;
};

// The palette colour of instance id `id` (> 0): a multiplicative hash of the id into a fixed
// palette of saturated colours, so colours do not depend on which other ids are present.
cv::Vec3b InstanceColour(int64_t id);

// Blend weight toward white of frame t of T: future_fade * t / (T - 1), 0 when T == 1.
double FadeAlpha(int t, int frames, double future_fade);

// `colour` blended toward white by alpha, rounded to nearest.
cv::Vec3b FadeTowardWhite(const cv::Vec3b& colour, double alpha);

// instance: integer [T,X,Y] (or [X,Y] = one frame); hdmap: [2,X,Y] uint8 or float, or
// undefined; flow: float [T,2,X,Y] or undefined. Returns CV_8UC3 of X*cell_pixels rows and
// Y*cell_pixels columns. Throws std::invalid_argument on shapes that do not agree.
cv::Mat RenderBev(const at::Tensor& instance, const at::Tensor& hdmap, const at::Tensor& flow,
                  const BevRenderOptions& options);

// A panel of the given size in kBackground with `text` centred, e.g. "no ground truth".
cv::Mat BlankPanel(int rows, int cols, const std::string& text);

}  // namespace tbp::visualize
