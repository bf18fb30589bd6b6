// GroundShader: the colours of the world that are not boxes, the ground and the sky.
//
// Contract: GroundColor(x, y, dist) is the BGR colour of the ground at global (x, y) seen from
// `dist` metres: the network's ground classes (asphalt with a fine texture, lane markings,
// crosswalks, sidewalk tiles, curbs, grass), the texture fading with distance so far ground
// does not alias, then blended into the horizon haze. With no network the ground is plain
// asphalt. SkyColor(elevation) is a vertical gradient (elevation = sin of the ray's angle above
// the horizon). Pure functions: rendering is deterministic whatever the thread count.
#pragma once

#include <opencv2/core.hpp>

#include "data/synthetic/road_network.h"

namespace tbp::synthetic {

class GroundShader {
 public:
  explicit GroundShader(const RoadNetwork* net) : net_(net) {}
  cv::Vec3b GroundColor(double x, double y, double dist) const;
  static cv::Vec3b SkyColor(double elevation);
  static cv::Vec3f Haze() { return {228.f, 222.f, 212.f}; }

 private:
  const RoadNetwork* net_;
};

}  // namespace tbp::synthetic
