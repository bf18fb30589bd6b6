#include "geometry/rigid.h"

#include <cmath>

#include "core/status.h"

namespace tbp::geometry {

Eigen::Quaterniond QuaternionFromWxyz(const QuatWxyz& wxyz) {
  // Named arguments in Eigen's (w, x, y, z) constructor order; storage order differs.
  Eigen::Quaterniond q(/*w=*/wxyz[0], /*x=*/wxyz[1], /*y=*/wxyz[2], /*z=*/wxyz[3]);
  q.normalize();
  return q;
}

QuatWxyz QuaternionToWxyz(const Eigen::Quaterniond& q) { return {q.w(), q.x(), q.y(), q.z()}; }

std::optional<std::string> QuaternionProblem(const QuatWxyz& q) {
  for (double v : q) {
    if (!std::isfinite(v)) return std::string("quaternion is not finite (NaN, null or infinite)");
  }
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (norm == 0.0) return std::string("quaternion has zero norm");
  if (std::abs(norm - 1.0) > kUnitNormTolerance) {
    return std::string(StrCat() << "quaternion norm " << norm << " is not 1 (tolerance " << kUnitNormTolerance << ")");
  }
  return std::nullopt;
}

double Yaw(const Eigen::Quaterniond& q) {
  // The z-y-x Euler yaw: atan2(2(wz + xy), 1 - 2(y^2 + z^2)).
  return std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()), 1.0 - 2.0 * (q.y() * q.y() + q.z() * q.z()));
}

Eigen::Matrix4d Rigid::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Rigid MakeRigid(const Vec3& translation, const QuatWxyz& rotation_wxyz) {
  Rigid r;
  r.rotation = QuaternionFromWxyz(rotation_wxyz).toRotationMatrix();
  r.translation = Eigen::Vector3d(translation[0], translation[1], translation[2]);
  return r;
}

Rigid Compose(const Rigid& a, const Rigid& b) {
  Rigid r;
  r.rotation = a.rotation * b.rotation;
  r.translation = a.rotation * b.translation + a.translation;
  return r;
}

Rigid Inverse(const Rigid& t) {
  Rigid r;
  r.rotation = t.rotation.transpose();
  r.translation = -(r.rotation * t.translation);
  return r;
}

Eigen::Matrix4d PoseMatrix(const Eigen::Vector3d& translation, const Eigen::Quaterniond& rotation) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Eigen::Matrix4d YawOnly(const Eigen::Matrix4d& pose) {
  const double yaw = std::atan2(pose(1, 0), pose(0, 0));
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  m.topRightCorner<3, 1>() = pose.topRightCorner<3, 1>();
  return m;
}

}  // namespace tbp::geometry
