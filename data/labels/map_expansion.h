// HD-map labels from the nuScenes map expansion (docs/data.md):
// `maps/expansion/<location>.json`, polygons in the global frame.
//
// Layers rasterised here: `drivable_area` (each record lists `polygon_tokens`) and `lane`
// (each record one `polygon_token`). A polygon is `exterior_node_tokens` minus its `holes`;
// nodes carry global x, y. Rasterised into the BEV grid of a pose (yaw-only ego frame) with
// the same lattice as the vehicle labels.
#pragma once

#include <Eigen/Geometry>

#include <map>
#include <string>
#include <vector>

#include "core/status.h"
#include "data/labels/label_types.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

struct MapPolygon {
  std::vector<Eigen::Vector2d> exterior;
  std::vector<std::vector<Eigen::Vector2d>> holes;
};

struct MapLayers {
  std::string location;
  std::vector<MapPolygon> drivable_area;
  std::vector<MapPolygon> lane;
};

// Parses one expansion file; errors name the file and the record or token at fault.
StatusOr<MapLayers> LoadMapExpansion(const std::string& path);

// [2, rows, cols], 1 = on: channel 0 drivable area, 1 lane, in the BEV frame of `ego_pose`
// (LIDAR_TOP ego -> global; its yaw-only version is used).
LabelArray<uint8_t> RasterizeMap(const MapLayers& map, const Eigen::Matrix4d& ego_pose, const geometry::BevGrid& grid);

}  // namespace tbp::labels
