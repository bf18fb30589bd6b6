// geometry/rigid_transform.h against hand-worked poses: the proto's [w, x, y, z] order, the
// size and unit-norm checks and their messages, and the tensor form.
#include "geometry/rigid_transform.h"

#include <cmath>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace tbp::geometry {
namespace {

RigidTransform Transform(const Vec3& t, const QuatWxyz& q) {
  RigidTransform out;
  RigidToProto(t, q, &out);
  return out;
}

TEST(RigidTransformTest, ProtoKeepsTheScalarFirstOrder) {
  const double h = std::sqrt(0.5);
  const RigidTransform t = Transform({1, 2, 3}, {h, 0, 0, h});  // 90 deg about z
  ASSERT_EQ(t.rotation_size(), 4);
  EXPECT_DOUBLE_EQ(t.rotation(0), h);
  EXPECT_DOUBLE_EQ(t.rotation(3), h);
  const Rigid r = RigidFromProto(t);
  const Eigen::Vector3d p = r.Apply(Eigen::Vector3d(1, 0, 0));  // (0, 1, 0) + (1, 2, 3)
  EXPECT_NEAR(p.x(), 1.0, 1e-12);
  EXPECT_NEAR(p.y(), 3.0, 1e-12);
  EXPECT_NEAR(p.z(), 3.0, 1e-12);
}

TEST(RigidTransformTest, ToProtoReplacesWhatWasThere) {
  RigidTransform t = Transform({9, 9, 9}, {1, 0, 0, 0});
  RigidToProto({1, 2, 3}, {1, 0, 0, 0}, &t);
  EXPECT_EQ(t.translation_size(), 3);
  EXPECT_EQ(t.rotation_size(), 4);
  EXPECT_DOUBLE_EQ(t.translation(0), 1.0);
}

TEST(RigidTransformTest, ChecksNameWhatIsWrong) {
  RigidTransform short_t;
  short_t.add_translation(1);
  const Status sizes = CheckRigidTransform(short_t, "CAM_FRONT sensor_to_ego");
  ASSERT_FALSE(sizes.ok());
  EXPECT_NE(sizes.message().find("CAM_FRONT sensor_to_ego needs 3 translation and 4 rotation values, has 1 and 0"),
            std::string::npos)
      << sizes.message();

  const RigidTransform not_unit = Transform({0, 0, 0}, {2, 0, 0, 0});
  EXPECT_TRUE(CheckRigidTransform(not_unit, "pose").ok());  // normalised when read
  const Status unit = CheckRigidTransform(not_unit, "pose", /*unit_rotation=*/true);
  ASSERT_FALSE(unit.ok());
  EXPECT_NE(unit.message().find("pose rotation: quaternion norm 2 is not 1"), std::string::npos) << unit.message();
}

TEST(RigidTransformTest, TensorIsTheHomogeneousMatrix) {
  const double h = std::sqrt(0.5);
  const at::Tensor m = RigidTransformTensor(Transform({1, 2, 3}, {h, 0, 0, h}), at::kFloat);
  EXPECT_EQ(m.scalar_type(), at::kFloat);
  ASSERT_EQ(m.sizes(), at::IntArrayRef({4, 4}));
  const float want[4][4] = {{0, -1, 0, 1}, {1, 0, 0, 2}, {0, 0, 1, 3}, {0, 0, 0, 1}};
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(m[r][c].item<float>(), want[r][c], 1e-6) << r << "," << c;
  }
}

TEST(RigidTest, YawOnlyDropsPitchAndRollAndKeepsTranslation) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX());
  const Eigen::Matrix4d flat = YawOnly(PoseMatrix({3, 4, 5}, q));
  EXPECT_NEAR(std::atan2(flat(1, 0), flat(0, 0)), 0.3, 1e-12);
  EXPECT_NEAR(flat(2, 2), 1.0, 1e-12);
  EXPECT_NEAR(flat(2, 3), 5.0, 1e-12);
  EXPECT_NEAR(Yaw(q), 0.3, 1e-12);
}

}  // namespace
}  // namespace tbp::geometry
