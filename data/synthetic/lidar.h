// Lidar: a 32-beam spinning scan of the ground and the boxes, and its .pcd.bin file.
//
// Contract: ScanLidar() casts 32 rings (elevations -30.67 .. +10.67 degrees, as the
// HDL-32E on the nuScenes car) x `azimuths` rays from the sensor, keeps the nearest hit within
// kMaxRange of the ground plane (z = 0) or a box, and returns the points in the SENSOR frame
// with intensity (boxes brighter than asphalt, lane paint brightest) and ring index, plus the
// number of points that hit each box id (num_lidar_pts). WritePcdBin() writes nuScenes'
// layout: float32 little-endian x, y, z, intensity, ring per point, no header.
#pragma once

#include <string>
#include <unordered_map>
#include <vector>

#include "core/status.h"
#include "data/synthetic/renderer.h"

namespace tbp::synthetic {

struct LidarScan {
  std::vector<float> points;          // 5 floats per point
  std::unordered_map<int, int> hits;  // box id -> points on it
  size_t size() const { return points.size() / 5; }
};

constexpr double kLidarMaxRange = 70.0;

LidarScan ScanLidar(const Eigen::Isometry3d& sensor_to_global, const std::vector<SceneBox>& boxes,
                    const RoadNetwork* net, int azimuths = 180);

Status WritePcdBin(const std::string& path, const LidarScan& scan);

}  // namespace tbp::synthetic
