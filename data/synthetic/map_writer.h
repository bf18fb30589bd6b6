// Map files of one location: the semantic-prior PNG (the `map` table's mask) and the map
// expansion JSON (the vector map that labels rasterise drivable area and lanes from).
//
// Contract: WriteMapMask() writes an 8-bit PNG at MapMask's native 0.1 m/pixel with the origin
// at the bottom-left (row = H - y / 0.1), 255 = drivable. BuildMapExpansion() returns the
// expansion document, version "1.3", canvas_edge [w, h] in metres and EVERY layer key the
// devkit's NuScenesMap reads (empty where this world has nothing of that kind): node, line,
// polygon; drivable_area (one polygon: the outer road rectangle with each block as a hole),
// road_segment (arms and intersection squares), lane (one polygon per directed lane, with
// from/to edge lines and divider segments), ped_crossing, walkway, stop_line, road_divider,
// lane_divider, connectivity (lane -> lanes reachable through the next intersection); and
// road_block, carpark_area, lane_connector, traffic_light, arcline_path_3 left empty. All
// coordinates are global (the ego_pose frame). Tokens come from `tokens`, salted by `location`.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "core/status.h"
#include "data/synthetic/road_network.h"
#include "data/synthetic/tokens.h"

namespace tbp::synthetic {

constexpr double kMapResolution = 0.1;  // metres per pixel, what MapMask assumes

Status WriteMapMask(const RoadNetwork& net, const std::string& png_path);

nlohmann::ordered_json BuildMapExpansion(const RoadNetwork& net, const std::string& location,
                                         const TokenFactory& tokens);

}  // namespace tbp::synthetic
