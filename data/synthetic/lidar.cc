#include "data/synthetic/lidar.h"

#include <cmath>
#include <fstream>
#include <limits>

namespace tbp::synthetic {
namespace {

// Ray / upright-box intersection by slabs in the box frame; returns the entry distance or +inf.
double HitBox(const Vec3& o, const Vec3& d, const Box3& box) {
  const Eigen::Matrix3d rt = box.Rotation().transpose();
  const Vec3 lo = rt * (o - box.center), ld = rt * d;
  const Vec3 half(box.wlh.y() / 2, box.wlh.x() / 2, box.wlh.z() / 2);
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(ld[k]) < 1e-12) {
      if (std::abs(lo[k]) > half[k]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double a = (-half[k] - lo[k]) / ld[k], b = (half[k] - lo[k]) / ld[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return std::numeric_limits<double>::infinity();
  }
  return t0 > 0 ? t0 : std::numeric_limits<double>::infinity();
}

float GroundIntensity(const RoadNetwork* net, double x, double y) {
  if (!net) return 8.f;
  switch (net->GroundAt(x, y)) {
    case GroundClass::kWhiteLine:
    case GroundClass::kYellowLine: return 60.f;
    case GroundClass::kSidewalk:
    case GroundClass::kCurb: return 20.f;
    case GroundClass::kGrass: return 4.f;
    default: return 8.f;
  }
}

}  // namespace

LidarScan ScanLidar(const Eigen::Isometry3d& sensor_to_global, const std::vector<SceneBox>& boxes,
                    const RoadNetwork* net, int azimuths) {
  constexpr int kRings = 32;
  LidarScan scan;
  const Eigen::Matrix3d R = sensor_to_global.linear();
  const Vec3 o = sensor_to_global.translation();
  const Eigen::Isometry3d global_to_sensor = sensor_to_global.inverse();
  // Only boxes that can be within range.
  std::vector<const SceneBox*> near;
  for (const SceneBox& b : boxes) {
    if ((b.box.center - o).head<2>().norm() < kLidarMaxRange + b.box.wlh.y()) near.push_back(&b);
  }
  for (int ring = 0; ring < kRings; ++ring) {
    const double elev = (-30.67 + ring * (41.34 / (kRings - 1))) * M_PI / 180.0;
    for (int a = 0; a < azimuths; ++a) {
      const double az = 2 * M_PI * a / azimuths;
      const Vec3 d = R * Vec3(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az), std::sin(elev));
      double best = kLidarMaxRange;
      int best_id = -1;
      if (d.z() < -1e-9) {
        const double t = -o.z() / d.z();
        if (t < best) best = t;
      }
      for (const SceneBox* b : near) {
        const double t = HitBox(o, d, b->box);
        if (t < best) best = t, best_id = b->id;
      }
      if (best >= kLidarMaxRange) continue;  // no return
      const Vec3 p = o + best * d;
      const Vec3 ps = global_to_sensor * p;
      const float intensity = best_id >= 0 ? 30.f : GroundIntensity(net, p.x(), p.y());
      scan.points.insert(scan.points.end(), {static_cast<float>(ps.x()), static_cast<float>(ps.y()),
                                             static_cast<float>(ps.z()), intensity, static_cast<float>(ring)});
      if (best_id >= 0) ++scan.hits[best_id];
    }
  }
  return scan;
}

Status WritePcdBin(const std::string& path, const LidarScan& scan) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return NotFoundError(StrCat() << "cannot write lidar file " << path);
  // x86/ARM hosts are little-endian, as nuScenes' files are.
  f.write(reinterpret_cast<const char*>(scan.points.data()),
          static_cast<std::streamsize>(scan.points.size() * sizeof(float)));
  if (!f) return DataLossError(StrCat() << "short write to lidar file " << path);
  return OkStatus();
}

}  // namespace tbp::synthetic
