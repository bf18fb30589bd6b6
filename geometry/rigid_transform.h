// The RigidTransform message (proto/frame.proto: a child -> parent pose as 3 translation and 4
// [w, x, y, z] rotation values) to and from the geometry of rigid.h and 4x4 tensors.
#pragma once

#include <string>

#include <ATen/core/Tensor.h>

#include "core/status.h"
#include "geometry/rigid.h"
#include "proto/frame.pb.h"

namespace tbp::geometry {

// OK when `t` has 3 translation and 4 rotation values; else InvalidArgument "<what> needs 3
// translation and 4 rotation values, has N and M". With `unit_rotation`, also the rotation
// must pass QuaternionProblem ("<what> rotation: <problem>"); without, it is normalised.
Status CheckRigidTransform(const RigidTransform& t, const std::string& what, bool unit_rotation = false);

// `t` (3 + 4 values, not checked here: call CheckRigidTransform first) as a Rigid.
Rigid RigidFromProto(const RigidTransform& t);
void RigidToProto(const Vec3& translation, const QuatWxyz& rotation_wxyz, RigidTransform* out);

// A frame's flat BEV frame G = YawOnly(lidar ego -> global), from its LIDAR_TOP ego pose: the
// frame its labels are drawn in, lift-splat splats into and the temporal buffer warps between.
// Errors as CheckRigidTransform, naming `what`; without `unit_rotation` the quaternion is
// normalised (lift-splat's lenience: the buffer, which needs exact poses, insists).
StatusOr<Eigen::Matrix4d> BevFrameToGlobal(const RigidTransform& lidar_ego_to_global, const std::string& what,
                                           bool unit_rotation = true);

// RigidFromProto(t).Matrix() as a [4, 4] tensor of `type`.
at::Tensor RigidTransformTensor(const RigidTransform& t, at::ScalarType type);

}  // namespace tbp::geometry
