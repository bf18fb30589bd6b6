// Ego motion and BEV warps against hand-worked values (docs/evaluation.md TC17) and against
// FIERY's formula evaluated independently by Python's torch (Debian python3-torch).
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

#include "core/npy_tensor.h"
#include "data/labels/bev_warp.h"
#include "data/labels/ego_motion.h"
#include "data/labels/grid_warp.h"
#include "geometry/rigid.h"

namespace tbp::labels {
namespace {

using Pixel = std::pair<int64_t, int64_t>;
Pixel Px(int64_t r, int64_t c) { return {r, c}; }

std::pair<int64_t, int64_t> ArgMax2d(const at::Tensor& m) {
  const int64_t i = m.flatten().argmax().item<int64_t>();
  return {i / m.size(1), i % m.size(1)};
}

at::Tensor OneHot(int r, int c) {
  at::Tensor m = at::zeros({1, 200, 200});
  m[0][r][c] = 1;
  return m;
}

TEST(WarpTest, FieryWarpMatchesTC17) {
  const geometry::BevGrid grid;
  auto warped = [&](Pose6 m) {
    return ArgMax2d(WarpBev(OneHot(120, 100), m, grid, WarpMode::kFieryExact, WarpSampling::kNearest)[0]);
  };
  EXPECT_EQ(warped({1, 0, 0, 0, 0, 0}), Px(122, 100));
  EXPECT_EQ(warped({0, 1, 0, 0, 0, 0}), Px(120, 98));
  EXPECT_EQ(warped({0, 0, 0, 0, 0, M_PI / 2}), Px(99, 120));
}

TEST(WarpTest, RigidWarpMovesContentAsTheRigidTransformSays) {
  // motion maps input points into the output frame: p_out = R p_in + t. A point 10 m ahead
  // (row 120 = 10 m / 0.5 + 100 lattice, cell centre 10.25 m) ...
  const geometry::BevGrid grid;
  auto warped = [&](Pose6 m) {
    return ArgMax2d(WarpBev(OneHot(120, 100), m, grid, WarpMode::kRigid, WarpSampling::kNearest)[0]);
  };
  // ... moves 1 m forward, 1 m left (+2 cols, the sign FIERY's warp gets wrong) ...
  EXPECT_EQ(warped({1, 0, 0, 0, 0, 0}), Px(122, 100));
  EXPECT_EQ(warped({0, 1, 0, 0, 0, 0}), Px(120, 102));
  // ... and a +90 deg yaw takes "ahead" to "left", then the translation is applied as is.
  EXPECT_EQ(warped({0, 0, 0, 0, 0, M_PI / 2}), Px(99, 120));
  EXPECT_EQ(warped({2, 0, 0, 0, 0, M_PI / 2}), Px(103, 120));
}

TEST(WarpTest, FieryWarpEqualsPythonTorchOnARandomMap) {
  const std::string dir = ::testing::TempDir();
  const geometry::BevGrid grid;
  at::Tensor x = at::rand({3, 200, 200});
  const Pose6 m{1.7, -2.3, 0, 0, 0, 0.3};
  ASSERT_TRUE(WriteNpy(dir + "/warp_in.npy", x).ok());
  for (auto [sampling, name] :
       {std::make_pair(WarpSampling::kBilinear, "bilinear"), std::make_pair(WarpSampling::kNearest, "nearest")}) {
    at::Tensor ours = WarpBev(x, m, grid, WarpMode::kFieryExact, sampling);
    const std::string script = dir + "/warp.py";
    std::ofstream(script)
        << "import numpy as np, torch, math, sys\n"
           "d, mode = sys.argv[1], sys.argv[2]\n"
           "x = torch.from_numpy(np.load(d + '/warp_in.npy'))[None]\n"
           "tx, ty, rz, E = 1.7, -2.3, 0.3, 50.0\n"
           "theta = torch.tensor([[[math.cos(rz), -math.sin(rz), ty / E],"
           " [math.sin(rz), math.cos(rz), -tx / E]]], dtype=torch.float32)\n"
           "grid = torch.nn.functional.affine_grid(theta, list(x.shape), align_corners=False)\n"
           "y = torch.nn.functional.grid_sample(x, grid, mode=mode, padding_mode='zeros', align_corners=False)\n"
           "np.save(d + '/warp_out.npy', y[0].numpy())\n";
    ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + dir + " " + name).c_str()), 0);
    auto theirs = ReadNpy(dir + "/warp_out.npy");
    ASSERT_TRUE(theirs.ok());
    // A convention slip (half a cell, align_corners) moves values by ~0.1. What remains is
    // float32 rounding of the source coordinates, ~1e-5 of a cell at 200 cells, which LibTorch
    // 2.x's grid_sample (the CUDA configuration's) rounds in another order than Python's 1.13:
    // up to 3e-5 on this map.
    EXPECT_TRUE(at::allclose(ours, *theirs, 1e-5, 5e-5))
        << name << ": max abs difference " << (ours - *theirs).abs().max().item<double>();
  }
}

// The source cell LibTorch's nearest grid_sample picks for every output cell (-1 outside):
// warping a map whose values are cell index + 1 returns them.
at::Tensor TorchSources(const Pose6& m, const geometry::BevGrid& grid, WarpMode mode) {
  const at::Tensor index =
      at::arange(1, grid.rows() * grid.cols() + 1, at::kFloat).reshape({1, grid.rows(), grid.cols()});
  return WarpBev(index, m, grid, mode, WarpSampling::kNearest)[0].round().to(at::kLong) - 1;
}

// Distance of x to the nearest half-integer (a tie of nearest sampling).
double ToTie(double x) { return std::abs(x - std::floor(x) - 0.5); }

TEST(GridWarpTest, NearestWarpMatchesTC17) {
  const geometry::BevGrid grid;
  auto lands = [&](Pose6 m, WarpMode mode) {
    const NearestWarp warp(m, grid, mode);
    for (int r = 0; r < grid.rows(); ++r) {
      for (int c = 0; c < grid.cols(); ++c) {
        if (warp.source(r, c) == 120 * grid.cols() + 100) return Px(r, c);
      }
    }
    return Px(-1, -1);
  };
  EXPECT_EQ(lands({1, 0, 0, 0, 0, 0}, WarpMode::kFieryExact), Px(122, 100));
  EXPECT_EQ(lands({0, 1, 0, 0, 0, 0}, WarpMode::kFieryExact), Px(120, 98));
  EXPECT_EQ(lands({0, 0, 0, 0, 0, M_PI / 2}, WarpMode::kFieryExact), Px(99, 120));
  EXPECT_EQ(lands({0, 1, 0, 0, 0, 0}, WarpMode::kRigid), Px(120, 102));
  EXPECT_EQ(lands({2, 0, 0, 0, 0, M_PI / 2}, WarpMode::kRigid), Px(103, 120));
}

TEST(GridWarpTest, NearestWarpPicksLibTorchsCellsExceptAtTies) {
  // The torch-free warp of the labels against LibTorch's grid_sample (the warp the labels
  // were made with before): over random ego motions, every cell samples the same source cell
  // unless its source coordinate is within float32 rounding of a half-cell tie.
  const geometry::BevGrid grid;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> shift(-12, 12), yaw(-0.6, 0.6);
  int64_t cells = 0, differing = 0;
  for (int k = 0; k < 40; ++k) {
    const Pose6 m{shift(rng), shift(rng), 0, 0, 0, k == 0 ? 0.0 : yaw(rng)};
    const WarpMode mode = k % 2 ? WarpMode::kRigid : WarpMode::kFieryExact;
    const NearestWarp ours(m, grid, mode);
    const at::Tensor theirs = TorchSources(m, grid, mode);
    const WarpTheta t = BevWarpTheta(m, grid, mode);
    const auto* src = theirs.data_ptr<int64_t>();
    for (int r = 0; r < grid.rows(); ++r) {
      for (int c = 0; c < grid.cols(); ++c) {
        ++cells;
        if (ours.source(r, c) == src[r * grid.cols() + c]) continue;
        ++differing;
        const double u = (2.0 * c + 1) / grid.cols() - 1, v = (2.0 * r + 1) / grid.rows() - 1;
        const double col = ((t[0][0] * u + t[0][1] * v + t[0][2] + 1) * grid.cols() - 1) / 2;
        const double row = ((t[1][0] * u + t[1][1] * v + t[1][2] + 1) * grid.rows() - 1) / 2;
        EXPECT_LT(std::min(ToTie(col), ToTie(row)), 1e-3) << "motion " << k << " cell (" << r << ", " << c << ")";
      }
    }
  }
  EXPECT_LE(differing, cells / 10000) << differing << " of " << cells << " cells differ";
  RecordProperty("differing_cells", std::to_string(differing) + " of " + std::to_string(cells));
}

TEST(EgoMotionTest, Pose6RoundTripAndEulerConvention) {
  const Pose6 v{1.0, -2.0, 0.5, 0.1, -0.2, 0.7};
  const Pose6 back = MatrixToPose6(Pose6ToMatrix(v));
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(back[k], v[k], 1e-12) << k;
  // Pure yaw: rz = atan2(-R01, R00) recovers it.
  Eigen::Matrix4d yaw =
      geometry::PoseMatrix({0, 0, 0}, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())));
  EXPECT_NEAR(MatrixToPose6(yaw)[5], 0.4, 1e-12);
}

TEST(EgoMotionTest, FutureMotionOfAnEgoDrivingForward) {
  // Ego at x = 0 facing +x, then at x = 2: a static point 10 m ahead at t is 8 m ahead at
  // t+1, so E_t translates by -2 m in x.
  const Eigen::Matrix4d p0 = geometry::PoseMatrix({0, 0, 0}, Eigen::Quaterniond::Identity());
  const Eigen::Matrix4d p1 = geometry::PoseMatrix({2, 0, 0}, Eigen::Quaterniond::Identity());
  const Pose6 e = FutureEgoMotion(p0, &p1);
  EXPECT_NEAR(e[0], -2.0, 1e-12);
  EXPECT_NEAR(e[1], 0.0, 1e-12);
  const Pose6 none = FutureEgoMotion(p1, nullptr);
  for (double c : none) EXPECT_EQ(c, 0.0);
  // Two steps of it, taken back into the first frame: +2 m, then +4 m.
  const auto back = FutureToPresent({e, e});
  ASSERT_EQ(back.size(), 2u);
  EXPECT_NEAR(back[0][0], 2.0, 1e-12);
  EXPECT_NEAR(back[1][0], 4.0, 1e-12);
}

TEST(EgoMotionTest, YawOnlyDropsPitchAndRoll) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitX());
  const Eigen::Matrix4d flat = geometry::YawOnly(geometry::PoseMatrix({3, 4, 5}, q));
  EXPECT_NEAR(flat(2, 2), 1.0, 1e-12);
  EXPECT_NEAR(std::atan2(flat(1, 0), flat(0, 0)), 0.5, 1e-12);
  EXPECT_EQ(flat(0, 3), 3);
  EXPECT_EQ(flat(2, 3), 5);
}

}  // namespace
}  // namespace tbp::labels
