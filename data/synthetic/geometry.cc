#include "data/synthetic/geometry.h"

#include <cmath>

namespace tbp::synthetic {

std::array<double, 4> ToWxyz(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond n = q.normalized();
  // One sign convention (w >= 0) so the same rotation always serialises the same way.
  if (n.w() < 0) n.coeffs() = -n.coeffs();
  return {n.w(), n.x(), n.y(), n.z()};
}

Eigen::Quaterniond YawQuaternion(double yaw) { return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Vec3::UnitZ())); }

std::array<double, 4> YawToWxyz(double yaw) { return {std::cos(yaw / 2), 0.0, 0.0, std::sin(yaw / 2)}; }

double WrapAngle(double a) {
  a = std::fmod(a + M_PI, 2 * M_PI);
  if (a <= 0) a += 2 * M_PI;
  return a - M_PI;
}

Eigen::Matrix3d Box3::Rotation() const { return Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix(); }

std::array<Vec3, 8> Box3::Corners() const {
  const Eigen::Matrix3d r = Rotation();
  std::array<Vec3, 8> out;
  for (int i = 0; i < 8; ++i) {
    const Vec3 local((i & 1 ? 0.5 : -0.5) * wlh.y(), (i & 2 ? 0.5 : -0.5) * wlh.x(), (i & 4 ? 0.5 : -0.5) * wlh.z());
    out[i] = center + r * local;
  }
  return out;
}

Eigen::Isometry3d PlanarPose(const Vec2& xy, double yaw) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  pose.translation() = Vec3(xy.x(), xy.y(), 0.0);
  return pose;
}

}  // namespace tbp::synthetic
