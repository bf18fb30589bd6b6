// CameraRenderer: draws one camera's view of the world with OpenCV.
//
// Contract: Render(ego_to_global, boxes) returns the BGR image, a per-pixel id buffer (the id
// of the box seen at each pixel, -1 where ground or sky) and, per box, the number of pixels
// its silhouette covers inside the image whether occluded or not (the visibility module
// divides the visible count by it). Sky and ground are ray-cast per pixel (ground plane
// z = 0, coloured by GroundShader); boxes are upright cuboids whose front-facing faces are
// clipped against the near plane (z_cam >= kNear, so nothing behind the camera is ever drawn),
// projected with K, filled with cv::fillConvexPoly and depth-tested per pixel against a
// z-buffer using the exact ray/face-plane depth. Faces are Lambert-shaded with a fixed sun;
// vehicles get window and wheel bands. Pure: equal inputs give equal pixels.
#pragma once

#include <array>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "data/synthetic/agents.h"
#include "data/synthetic/camera_rig.h"
#include "data/synthetic/ground_shader.h"

namespace tbp::synthetic {

struct SceneBox {
  int id = 0;  // >= 0, unique within one Render call
  Box3 box;
  std::array<uint8_t, 3> bgr = {128, 128, 128};
  BodyStyle style = BodyStyle::kCar;
};

struct RenderOutput {
  cv::Mat image;                                   // CV_8UC3, BGR
  cv::Mat ids;                                     // CV_32SC1, -1 = no box
  std::unordered_map<int, int> silhouette_pixels;  // id -> pixels covered if nothing occluded it
};

class CameraRenderer {
 public:
  static constexpr double kNear = 0.1;  // metres in front of the camera centre

  CameraRenderer(CameraModel camera, const RoadNetwork* net);
  const CameraModel& camera() const { return cam_; }

  RenderOutput Render(const Eigen::Isometry3d& ego_to_global, const std::vector<SceneBox>& boxes) const;

  // Pixel (u, v) of a global point; false when it is behind the near plane.
  bool Project(const Eigen::Isometry3d& ego_to_global, const Vec3& p_global, Vec2* uv) const;

  // The Lambert-shaded colour of a surface of colour `bgr` whose normal is `normal_global`.
  static cv::Vec3b Shade(const cv::Vec3b& bgr, const Vec3& normal_global);

 private:
  void DrawGround(const Eigen::Isometry3d& cam_to_global, cv::Mat& image) const;
  void DrawBox(const Eigen::Isometry3d& global_to_cam, const SceneBox& box, cv::Mat& image, cv::Mat& ids, cv::Mat& zbuf,
               int* silhouette) const;

  CameraModel cam_;
  GroundShader shader_;
  std::vector<double> xn_, yn_;  // normalised ray coordinates per column / row
};

}  // namespace tbp::synthetic
