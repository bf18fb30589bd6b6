// Geometry shared by the world, the renderer and the writers.
//
// Contract: nuScenes conventions throughout. Quaternions leave this file as arrays in
// (w, x, y, z) order (nuScenes' order, not Eigen's storage order); yaw is a rotation about +z,
// counter-clockwise seen from above, 0 = global +x. A Box3 is an upright box: centre (global,
// metres), yaw, size (w, l, h) with l along the heading and w across it, as nuScenes' wlh.
#pragma once

#include <array>

#include <Eigen/Geometry>

namespace tbp::synthetic {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

// (w, x, y, z) of a rotation, as nuScenes stores it.
std::array<double, 4> ToWxyz(const Eigen::Quaterniond& q);
std::array<double, 4> YawToWxyz(double yaw);
Eigen::Quaterniond YawQuaternion(double yaw);
// Wraps an angle to (-pi, pi].
double WrapAngle(double a);

struct Box3 {
  Vec3 center = Vec3::Zero();
  double yaw = 0;
  Vec3 wlh = Vec3::Ones();  // width (across), length (along heading), height

  // Rotation of the box frame (x forward along the length, y left, z up) into the global frame.
  Eigen::Matrix3d Rotation() const;
  // The 8 corners: index bit 0 = front(+x)/back, bit 1 = left(+y)/right, bit 2 = top/bottom.
  std::array<Vec3, 8> Corners() const;
};

// A rigid pose from a 2-D position and yaw, z = 0 (nuScenes ego poses are planar).
Eigen::Isometry3d PlanarPose(const Vec2& xy, double yaw);

}  // namespace tbp::synthetic
