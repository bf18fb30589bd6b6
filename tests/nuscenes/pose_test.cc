// Quaternion parsing and the sensor -> ego -> global chain against hand-computed values.
// (the maths is geometry/rigid.h; the nuScenes records enter through pose.h.)
#include "data/nuscenes/pose.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace tbp::nuscenes {
namespace {

constexpr double kEps = 1e-9;

void ExpectNear(const Eigen::Vector3d& got, const Eigen::Vector3d& want) {
  EXPECT_NEAR(got.x(), want.x(), kEps) << got.transpose();
  EXPECT_NEAR(got.y(), want.y(), kEps) << got.transpose();
  EXPECT_NEAR(got.z(), want.z(), kEps) << got.transpose();
}

TEST(PoseTest, WxyzOrderIsScalarFirst) {
  const double h = std::sqrt(0.5);
  const Eigen::Quaterniond q = geometry::QuaternionFromWxyz({h, 0.0, 0.0, h});  // 90 deg about z
  EXPECT_NEAR(q.w(), h, kEps);
  EXPECT_NEAR(q.z(), h, kEps);
  EXPECT_NEAR(q.coeffs()[3], h, kEps);  // Eigen stores w last
  EXPECT_NEAR(q.coeffs()[0], 0.0, kEps);
  ExpectNear(q * Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0));
  EXPECT_NEAR(geometry::Yaw(q), M_PI / 2, kEps);
  const QuatWxyz back = geometry::QuaternionToWxyz(q);
  EXPECT_NEAR(back[0], h, kEps);
  EXPECT_NEAR(back[3], h, kEps);
}

TEST(PoseTest, ReadingXyzwByMistakeWouldDiffer) {
  // [w, x, y, z] = [0, 0, 0, 1] is 180 deg about z; read as x,y,z,w it would be 180 deg about x.
  const Eigen::Quaterniond q = geometry::QuaternionFromWxyz({0.0, 0.0, 0.0, 1.0});
  ExpectNear(q * Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0, 0));
  ExpectNear(q * Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 1));
}

TEST(PoseTest, NuScenesFrontCameraLooksForward) {
  // CAM_FRONT of the v1.0 rig (docs/data.md): optical axis (camera z) = ego +x,
  // (This one is about -1 times its own xyzw reading, so it cannot catch an order bug.)
  // image right (camera x) = ego -y, image down (camera y) = ego -z.
  const Eigen::Quaterniond q = geometry::QuaternionFromWxyz({0.49980, -0.50303, 0.49978, -0.49737});
  const Eigen::Vector3d forward = q * Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d right = q * Eigen::Vector3d(1, 0, 0);
  const Eigen::Vector3d down = q * Eigen::Vector3d(0, 1, 0);
  EXPECT_GT(forward.x(), 0.99);
  EXPECT_LT(right.y(), -0.99);
  EXPECT_LT(down.z(), -0.99);
}

TEST(PoseTest, CameraToEgoToGlobalToPresentEgoRoundTrip) {
  CalibratedSensor cam;
  cam.translation = {1.0, 0.0, 1.5};
  cam.rotation = {0.5, -0.5, 0.5, -0.5};  // exact CAM_FRONT-like rotation
  EgoPose then;
  then.translation = {10.0, 5.0, 0.0};
  then.rotation = {std::sqrt(0.5), 0.0, 0.0, std::sqrt(0.5)};  // yaw 90 deg
  EgoPose present;
  present.translation = {10.0, 0.0, 0.0};
  present.rotation = {1.0, 0.0, 0.0, 0.0};

  const Eigen::Vector3d p_cam(0, 0, 10);  // 10 m along the optical axis
  const Eigen::Vector3d p_ego = SensorToEgo(cam).Apply(p_cam);
  ExpectNear(p_ego, Eigen::Vector3d(11, 0, 1.5));
  const Eigen::Vector3d p_global = EgoToGlobal(then).Apply(p_ego);
  ExpectNear(p_global, Eigen::Vector3d(10, 16, 1.5));  // rotate (11,0) by 90 deg, add (10,5)
  const geometry::Rigid cam_to_present = geometry::Compose(geometry::Inverse(EgoToGlobal(present)),
                                                           geometry::Compose(EgoToGlobal(then), SensorToEgo(cam)));
  ExpectNear(cam_to_present.Apply(p_cam), Eigen::Vector3d(0, 16, 1.5));
  ExpectNear(geometry::Inverse(cam_to_present).Apply(Eigen::Vector3d(0, 16, 1.5)), p_cam);
  // The homogeneous matrix agrees with Apply.
  const Eigen::Vector4d h = cam_to_present.Matrix() * Eigen::Vector4d(0, 0, 10, 1);
  ExpectNear(h.head<3>(), Eigen::Vector3d(0, 16, 1.5));
}

TEST(PoseTest, YawOnlyEgoPoseKeepsTheQuaternionsYaw) {
  EgoPose pose;
  pose.translation = {1.0, 2.0, 0.0};
  // yaw 90 deg, then pitch 10 deg about the new y: z-y-x Euler.
  const Eigen::Quaterniond q = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(10.0 * M_PI / 180, Eigen::Vector3d::UnitY());
  pose.rotation = geometry::QuaternionToWxyz(q);
  const Eigen::Matrix4d flat = geometry::YawOnly(EgoToGlobal(pose).Matrix());
  ExpectNear((flat * Eigen::Vector4d(1, 0, 0, 1)).head<3>(), Eigen::Vector3d(1, 3, 0));
  // The matrix's yaw, atan2(R10, R00), is the quaternion's z-y-x Euler yaw.
  EXPECT_NEAR(std::atan2(flat(1, 0), flat(0, 0)), geometry::Yaw(q), kEps);
  EXPECT_GT(std::abs(EgoToGlobal(pose).Apply(Eigen::Vector3d(1, 0, 0)).z()), 0.1);
}

TEST(PoseTest, QuaternionProblems) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(geometry::QuaternionProblem({1, 0, 0, 0}).has_value());
  EXPECT_FALSE(geometry::QuaternionProblem({1 + 5e-7, 0, 0, 0}).has_value());
  ASSERT_TRUE(geometry::QuaternionProblem({1 + 5e-6, 0, 0, 0}).has_value());
  EXPECT_NE(geometry::QuaternionProblem({2, 0, 0, 0})->find("norm"), std::string::npos);
  EXPECT_NE(geometry::QuaternionProblem({0, 0, 0, 0})->find("zero norm"), std::string::npos);
  EXPECT_NE(geometry::QuaternionProblem({nan, 0, 0, 1})->find("not finite"), std::string::npos);
  EXPECT_NE(geometry::QuaternionProblem({std::numeric_limits<double>::infinity(), 0, 0, 0})->find("not finite"),
            std::string::npos);
}

}  // namespace
}  // namespace tbp::nuscenes
