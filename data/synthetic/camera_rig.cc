#include "data/synthetic/camera_rig.h"

#include <cmath>

namespace tbp::synthetic {
namespace {

struct RigEntry {
  const char* channel;
  double f, cx, cy;  // at 1600 x 900
  double yaw_deg;    // optical axis in the ego frame
  double x, y, z;    // position in the ego frame (m)
};

// Intrinsics: the published v1.0 values; positions close to the real calibrated_sensor rows.
const RigEntry kRig[] = {
    {"CAM_FRONT_LEFT", 1272.598, 826.615, 479.752, 55, 1.52387, 0.49463, 1.50932},
    {"CAM_FRONT", 1266.417, 816.267, 491.507, 0, 1.70079, 0.01595, 1.51096},
    {"CAM_FRONT_RIGHT", 1260.847, 807.968, 495.334, -55, 1.55085, -0.49340, 1.49576},
    {"CAM_BACK_LEFT", 1256.741, 792.113, 492.776, 110, 1.03570, 0.48480, 1.59100},
    {"CAM_BACK", 809.221, 829.220, 481.778, 180, 0.02832, 0.00345, 1.57910},
    {"CAM_BACK_RIGHT", 1259.514, 807.253, 501.196, -110, 1.01489, -0.48028, 1.56240},
};

}  // namespace

Eigen::Matrix3d CameraRotation(double yaw) {
  Eigen::Matrix3d base;
  // Columns: the camera's x, y, z axes in ego coordinates.
  base << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * base;
}

std::vector<CameraModel> MakeNuScenesRig(int width, int height) {
  const double sx = width / 1600.0, sy = height / 900.0;
  std::vector<CameraModel> rig;
  for (const RigEntry& e : kRig) {
    CameraModel cam;
    cam.channel = e.channel;
    cam.width = width;
    cam.height = height;
    cam.K << e.f * sx, 0, (e.cx + 0.5) * sx - 0.5, 0, e.f * sy, (e.cy + 0.5) * sy - 0.5, 0, 0, 1;
    cam.sensor_to_ego.linear() = CameraRotation(e.yaw_deg * M_PI / 180.0);
    cam.sensor_to_ego.translation() = Eigen::Vector3d(e.x, e.y, e.z);
    rig.push_back(cam);
  }
  return rig;
}

Eigen::Isometry3d LidarToEgo() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(0.943713, 0.0, 1.84023);
  return t;
}

}  // namespace tbp::synthetic
