// CameraRig: the six nuScenes cameras and the top lidar, as calibrated_sensor records need.
//
// Contract: MakeNuScenesRig(w, h) returns the channels in the devkit's order (CAM_FRONT_LEFT,
// CAM_FRONT, CAM_FRONT_RIGHT, CAM_BACK_LEFT, CAM_BACK, CAM_BACK_RIGHT) with the published
// 1600x900 intrinsics (docs/data.md, rig appendix) scaled to w x h, and sensor->ego
// extrinsics close to the real rig: a camera frame is x right, y down, z forward (OpenCV), its
// optical axis yawed in the ego frame (x forward, y left, z up) by the listed angle. Scaling
// keeps pixel centres aligned: c' = (c + 0.5) * s - 0.5, f' = f * s.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace tbp::synthetic {

struct CameraModel {
  std::string channel;
  int width = 1600, height = 900;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Isometry3d sensor_to_ego = Eigen::Isometry3d::Identity();
};

std::vector<CameraModel> MakeNuScenesRig(int width, int height);

// LIDAR_TOP: on the roof, yawed -90 degrees like the real sensor (its x axis points right).
Eigen::Isometry3d LidarToEgo();

// The rotation of a camera looking along ego +x (camera z -> ego x, camera x -> ego -y,
// camera y -> ego -z), then yawed by `yaw` about ego z.
Eigen::Matrix3d CameraRotation(double yaw);

}  // namespace tbp::synthetic
