// Rigid transforms, quaternions and yaw-only poses: the one place the project does this maths.
//
// Contract:
//  - Quaternions are stored as nuScenes and the protos store them, [w, x, y, z].
//    QuaternionFromWxyz is THE place that turns them into Eigen (whose constructor also takes w
//    first, but whose coeffs() and Map<> storage are x, y, z, w; never copy the four numbers in
//    bulk). It normalizes, so call it only on values QuaternionProblem accepts.
//  - A Rigid maps points of a child frame into its parent: p_parent = R * p_child + t.
//    Compose(a, b) applies b first, then a; Inverse undoes.
//  - QuaternionProblem: empty when the quaternion is finite and unit-norm within
//    kUnitNormTolerance (relative), else a message ("not finite", "zero norm", "norm ...").
//  - YawOnly keeps a pose's translation and the rotation's yaw (about +z): FIERY's "flat" BEV
//    frame, in which the grid's rows are forward x and its columns left y.
// Torch-free and proto-free (Eigen and core/status.h only), so the nuScenes reader uses it too.
#pragma once

#include <array>
#include <optional>
#include <string>

#include <Eigen/Geometry>

namespace tbp::geometry {

using Vec3 = std::array<double, 3>;
using QuatWxyz = std::array<double, 4>;  // w, x, y, z

inline constexpr double kUnitNormTolerance = 1e-6;

Eigen::Quaterniond QuaternionFromWxyz(const QuatWxyz& wxyz);
QuatWxyz QuaternionToWxyz(const Eigen::Quaterniond& q);
std::optional<std::string> QuaternionProblem(const QuatWxyz& wxyz);

// Yaw (rotation about +z, radians, counter-clockwise seen from above) of a quaternion, as
// pyquaternion's yaw_pitch_roll[0].
double Yaw(const Eigen::Quaterniond& q);

struct Rigid {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Eigen::Matrix4d Matrix() const;  // homogeneous 4x4
};

Rigid MakeRigid(const Vec3& translation, const QuatWxyz& rotation_wxyz);
Rigid Compose(const Rigid& a, const Rigid& b);  // a after b: p -> a(b(p))
Rigid Inverse(const Rigid& t);

// The homogeneous 4x4 of a translation and a rotation (normalised first).
Eigen::Matrix4d PoseMatrix(const Eigen::Vector3d& translation, const Eigen::Quaterniond& rotation);

// The yaw-only version of a pose (rotation about z only, yaw = atan2(R10, R00)), same
// translation.
Eigen::Matrix4d YawOnly(const Eigen::Matrix4d& pose);

}  // namespace tbp::geometry
