// Quaternions and rigid transforms of the nuScenes frames (reference §1.5, DESIGN.md §6).
//
// Contract:
//  - nuScenes stores quaternions as [w, x, y, z]. QuaternionFromWxyz is THE place that
//    turns them into Eigen (whose constructor also takes w first, but whose coeffs() and
//    Map<> storage are x, y, z, w; never copy the four numbers in bulk). It normalizes, so
//    call it only on values QuaternionProblem accepts.
//  - A Rigid maps points of a child frame into its parent: p_parent = R * p_child + t.
//    SensorToEgo(calibrated_sensor) and EgoToGlobal(ego_pose) are the two nuScenes links;
//    Compose(a, b) applies b first, then a; Inverse undoes.
//  - QuaternionProblem: empty when the quaternion is finite and unit-norm within
//    kUnitNormTolerance (relative), else a message ("not finite", "zero norm", "norm ...").
#pragma once

#include <optional>
#include <string>

#include <Eigen/Geometry>

#include "stages/nuscenes/tables.h"

namespace tbp::nuscenes {

inline constexpr double kUnitNormTolerance = 1e-6;

Eigen::Quaterniond QuaternionFromWxyz(const QuatWxyz& wxyz);
QuatWxyz QuaternionToWxyz(const Eigen::Quaterniond& q);
std::optional<std::string> QuaternionProblem(const QuatWxyz& wxyz);

// Yaw (rotation about +z, radians, counter-clockwise seen from above) of a quaternion, as
// pyquaternion's yaw_pitch_roll[0]; FIERY builds the BEV frame from it.
double Yaw(const Eigen::Quaterniond& q);

struct Rigid {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Eigen::Matrix4d Matrix() const;  // homogeneous 4x4
};

Rigid MakeRigid(const Vec3& translation, const QuatWxyz& rotation_wxyz);
Rigid SensorToEgo(const CalibratedSensor& cs);
Rigid EgoToGlobal(const EgoPose& pose);
Rigid Compose(const Rigid& a, const Rigid& b);  // a after b: p -> a(b(p))
Rigid Inverse(const Rigid& t);
// The ego pose reduced to its yaw (no pitch and roll), FIERY's "flat" BEV frame.
Rigid FlatEgoToGlobal(const EgoPose& pose);

}  // namespace tbp::nuscenes
