// RoadNetwork: the static world of one map location, a Manhattan grid of two-way roads.
//
// Contract: G x G intersections ("nodes") spaced `spacing` metres apart, offset by `margin`
// from the map origin so every global coordinate is positive (nuScenes maps have their origin
// at the bottom-left corner). Each road, between neighbouring nodes, has in cross-section
// (from its axis outwards, per side): one 3.5 m lane, a 2.5 m parking strip, a 3 m sidewalk.
// Drivable area = lanes + parking strips + intersection squares; lanes are directed (one per
// direction), on the right of the axis for right-hand traffic, on the left otherwise
// (Singapore). Nodes of degree >= 3 have traffic lights with a fixed two-phase cycle.
// Everything here is a pure function of the construction parameters.
#pragma once

#include <cstdint>
#include <vector>

#include "data/synthetic/geometry.h"

namespace tbp::synthetic {

enum class GroundClass : uint8_t {
  kGrass,
  kSidewalk,
  kCurb,
  kRoad,        // lane asphalt and intersection squares
  kParking,     // parking strip asphalt (drivable, not a lane)
  kWhiteLine,   // lane edge lines, crosswalk stripes, stop lines
  kYellowLine,  // the centre double line
};

// One directed lane between two neighbouring nodes; its centreline runs from the edge of the
// `from` intersection square to the edge of the `to` square.
struct Lane {
  int from_node = 0, to_node = 0;
  Vec2 start, end, dir;  // dir: unit, from -> to
  Vec2 right;            // unit normal pointing to the driver's right
  double length = 0;
};

// A parking place on the strip beside a lane: centre and heading (the lane's direction).
struct ParkingSlot {
  Vec2 xy;
  double yaw;
  int lane;
};

class RoadNetwork {
 public:
  static constexpr double kLaneWidth = 3.5;
  static constexpr double kParkingWidth = 2.5;
  static constexpr double kSidewalkWidth = 3.0;
  static constexpr double kHalfRoad = kLaneWidth + kParkingWidth;  // axis to curb: 6 m
  static constexpr double kCrosswalkNear = 6.5;                    // crosswalk band, measured from a node's axis
  static constexpr double kCrosswalkFar = 9.5;
  static constexpr double kStopLine = 10.0;    // stop line distance from the node's axis
  static constexpr double kLightCycle = 20.0;  // seconds

  struct Params {
    int grid = 4;                       // nodes per side
    double spacing = 70.0;              // metres between neighbouring nodes
    double margin = 40.0;               // metres from the map origin to the first node
    bool right_hand = true;             // right-hand traffic
    std::vector<double> light_offsets;  // per node, seconds; empty = all 0
  };

  explicit RoadNetwork(Params params);

  int grid() const { return p_.grid; }
  double spacing() const { return p_.spacing; }
  bool right_hand() const { return p_.right_hand; }
  // Side length of the square map canvas in metres.
  double CanvasSize() const { return 2 * p_.margin + (p_.grid - 1) * p_.spacing; }
  int NumNodes() const { return p_.grid * p_.grid; }
  Vec2 NodePos(int node) const;
  int NodeDegree(int node) const;
  double AxisX(int i) const { return p_.margin + i * p_.spacing; }
  double AxisY(int j) const { return p_.margin + j * p_.spacing; }

  const std::vector<Lane>& lanes() const { return lanes_; }
  // Lanes that leave `node`.
  const std::vector<int>& OutgoingLanes(int node) const { return outgoing_[node]; }
  // Lanes that end at `node`.
  const std::vector<int>& IncomingLanes(int node) const { return incoming_[node]; }

  // The ground at a global point, for rendering, lidar intensity and the map mask.
  GroundClass GroundAt(double x, double y) const;
  bool IsDrivable(double x, double y) const;

  // Whether a vehicle arriving at `node` along `dir` may enter at time t (seconds of scene
  // time). Nodes without lights are always open.
  bool LightOpen(int node, const Vec2& dir, double t) const;

  // Every parking place along the strips, in a fixed order; agents pick from these.
  std::vector<ParkingSlot> ParkingSlots() const;
  // Closed loop (first point repeated last) along the sidewalks around block (i, j), with i, j in
  // [0, grid-2], `inset` metres from the road axes.
  std::vector<Vec2> BlockLoop(int i, int j, double inset) const;

 private:
  Params p_;
  std::vector<Lane> lanes_;
  std::vector<std::vector<int>> outgoing_, incoming_;
};

}  // namespace tbp::synthetic
