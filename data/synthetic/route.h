// Routes: the paths agents follow through the road network.
//
// Contract: BuildLaneRoute chains lanes from `first_lane` through intersections (straight,
// left or right, never a U-turn; turns are quadratic Bezier arcs inside the intersection
// square) until the path is at least `min_length` long, recording a gate at every
// intersection entry so the traffic model can stop at red lights. BuildLoopRoute repeats a
// closed sidewalk loop (optionally reversed) from a start fraction, for pedestrians.
#pragma once

#include <vector>

#include "data/synthetic/polyline.h"
#include "data/synthetic/rng.h"
#include "data/synthetic/road_network.h"

namespace tbp::synthetic {

struct RouteGate {
  double s = 0;  // arc length where the route leaves the lane and enters the intersection
  int node = 0;
  Vec2 dir;  // direction of arrival
};

struct Route {
  Polyline path;
  std::vector<RouteGate> gates;  // increasing s
  int turns = 0;
};

// `turn_share`: probability of turning at an intersection where going straight is possible.
Route BuildLaneRoute(const RoadNetwork& net, int first_lane, double min_length, Rng& rng, double turn_share = 0.45);
Route BuildLoopRoute(const std::vector<Vec2>& loop, bool reverse, double start_fraction, double min_length);

}  // namespace tbp::synthetic
