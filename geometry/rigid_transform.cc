#include "geometry/rigid_transform.h"

#include "geometry/matrix_tensor.h"

namespace tbp::geometry {

Status CheckRigidTransform(const RigidTransform& t, const std::string& what, bool unit_rotation) {
  TBP_RET_CHECK(t.translation_size() == 3 && t.rotation_size() == 4,
                what << " needs 3 translation and 4 rotation values, has " << t.translation_size() << " and "
                     << t.rotation_size());
  if (!unit_rotation) return OkStatus();
  if (auto problem = QuaternionProblem({t.rotation(0), t.rotation(1), t.rotation(2), t.rotation(3)})) {
    return InvalidArgumentError(StrCat() << what << " rotation: " << *problem);
  }
  return OkStatus();
}

Rigid RigidFromProto(const RigidTransform& t) {
  return MakeRigid({t.translation(0), t.translation(1), t.translation(2)},
                   {t.rotation(0), t.rotation(1), t.rotation(2), t.rotation(3)});
}

void RigidToProto(const Vec3& translation, const QuatWxyz& rotation_wxyz, RigidTransform* out) {
  out->clear_translation();
  out->clear_rotation();
  for (double v : translation) out->add_translation(v);
  for (double v : rotation_wxyz) out->add_rotation(v);
}

StatusOr<Eigen::Matrix4d> BevFrameToGlobal(const RigidTransform& lidar_ego_to_global, const std::string& what,
                                           bool unit_rotation) {
  TBP_RETURN_IF_ERROR(CheckRigidTransform(lidar_ego_to_global, what, unit_rotation));
  return YawOnly(RigidFromProto(lidar_ego_to_global).Matrix());
}

at::Tensor RigidTransformTensor(const RigidTransform& t, at::ScalarType type) {
  return Matrix4dToTensor(RigidFromProto(t).Matrix(), type);
}

}  // namespace tbp::geometry
