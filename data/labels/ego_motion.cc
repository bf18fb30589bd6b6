#include "data/labels/ego_motion.h"

#include <cmath>

namespace tbp::labels {

Pose6 MatrixToPose6(const Eigen::Matrix4d& m) {
  // R = Rx * Ry * Rz:  R02 = sin(ry), R12 = -sin(rx)cos(ry), R22 = cos(rx)cos(ry),
  //                    R01 = -cos(ry)sin(rz), R00 = cos(ry)cos(rz).
  const double ry = std::asin(std::clamp(m(0, 2), -1.0, 1.0));
  const double rx = std::atan2(-m(1, 2), m(2, 2));
  const double rz = std::atan2(-m(0, 1), m(0, 0));
  return {m(0, 3), m(1, 3), m(2, 3), rx, ry, rz};
}

Eigen::Matrix4d Pose6ToMatrix(const Pose6& v) {
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(v[3], Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(v[4], Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(v[5], Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(v[0], v[1], v[2]);
  return m;
}

Pose6 FutureEgoMotion(const Eigen::Matrix4d& pose_t, const Eigen::Matrix4d* pose_next) {
  if (pose_next == nullptr) return {0, 0, 0, 0, 0, 0};
  return MatrixToPose6(pose_next->inverse() * pose_t);
}

std::vector<Pose6> FutureToPresent(const std::vector<Pose6>& motions) {
  std::vector<Pose6> out;
  Eigen::Matrix4d acc = Eigen::Matrix4d::Identity();
  for (const Pose6& e : motions) {
    acc = acc * Pose6ToMatrix(e).inverse();
    acc = Pose6ToMatrix(MatrixToPose6(acc));  // FIERY converts after every step
    out.push_back(MatrixToPose6(acc));
  }
  return out;
}

}  // namespace tbp::labels
