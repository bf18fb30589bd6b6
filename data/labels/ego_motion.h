// Ego motion between frames, with FIERY's conventions (poses themselves: geometry/rigid.h).
//
// A pose P is ego -> global as a 4x4 matrix (full quaternion, 3-D translation). The motion
// from frame t to t+1 is E_t = inv(P_{t+1}) * P_t: it maps a point in frame t's ego
// coordinates to frame t+1's. FIERY stores motions as 6-vectors (tx, ty, tz, rx, ry, rz)
// with the XYZ Euler split R = Rx * Ry * Rz, and converts back whenever it composes, so
// composition goes through that round trip here too.
#pragma once

#include <Eigen/Geometry>

#include <array>
#include <vector>

namespace tbp::labels {

using Pose6 = std::array<double, 6>;  // tx, ty, tz, rx, ry, rz

// Matrix <-> 6-vector with R = Rx(rx) * Ry(ry) * Rz(rz).
Pose6 MatrixToPose6(const Eigen::Matrix4d& m);
Eigen::Matrix4d Pose6ToMatrix(const Pose6& v);

// E_t = inv(P_{t+1}) * P_t, as a 6-vector; identity when `next` is null (last sample).
Pose6 FutureEgoMotion(const Eigen::Matrix4d& pose_t, const Eigen::Matrix4d* pose_next);

// C_k for each k >= 1: the transform taking frame p+k into frame p,
// inv(E_p) * inv(E_{p+1}) * ... * inv(E_{p+k-1}), each factor through its 6-vector.
// `motions[j]` is E_{p+j}. Returns C_1 .. C_{motions.size()}.
std::vector<Pose6> FutureToPresent(const std::vector<Pose6>& motions);

}  // namespace tbp::labels
