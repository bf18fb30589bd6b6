#include "data/synthetic/road_network.h"

#include <algorithm>
#include <cmath>

namespace tbp::synthetic {

RoadNetwork::RoadNetwork(Params params) : p_(std::move(params)) {
  const int g = p_.grid;
  outgoing_.assign(g * g, {});
  incoming_.assign(g * g, {});
  const double side = p_.right_hand ? 1.0 : -1.0;
  auto add_lane = [&](int a, int b) {
    Lane lane;
    lane.from_node = a;
    lane.to_node = b;
    lane.dir = (NodePos(b) - NodePos(a)).normalized();
    lane.right = Vec2(lane.dir.y(), -lane.dir.x());
    const Vec2 offset = side * lane.right * (kLaneWidth / 2);
    lane.start = NodePos(a) + lane.dir * kHalfRoad + offset;
    lane.end = NodePos(b) - lane.dir * kHalfRoad + offset;
    lane.length = (lane.end - lane.start).norm();
    outgoing_[a].push_back(static_cast<int>(lanes_.size()));
    incoming_[b].push_back(static_cast<int>(lanes_.size()));
    lanes_.push_back(lane);
  };
  for (int j = 0; j < g; ++j) {
    for (int i = 0; i < g; ++i) {
      const int n = j * g + i;
      if (i + 1 < g) add_lane(n, n + 1), add_lane(n + 1, n);
      if (j + 1 < g) add_lane(n, n + g), add_lane(n + g, n);
    }
  }
}

Vec2 RoadNetwork::NodePos(int node) const { return Vec2(AxisX(node % p_.grid), AxisY(node / p_.grid)); }

int RoadNetwork::NodeDegree(int node) const { return static_cast<int>(outgoing_[node].size()); }

GroundClass RoadNetwork::GroundAt(double x, double y) const {
  const int g = p_.grid;
  const double s = p_.spacing;
  const int i = std::clamp(static_cast<int>(std::lround((x - p_.margin) / s)), 0, g - 1);
  const int j = std::clamp(static_cast<int>(std::lround((y - p_.margin) / s)), 0, g - 1);
  const double dx = x - AxisX(i), dy = y - AxisY(j);
  const double adx = std::abs(dx), ady = std::abs(dy);
  const double lo = p_.margin, hi = p_.margin + (g - 1) * s;
  const bool v_span = y >= lo - kHalfRoad && y <= hi + kHalfRoad;
  const bool h_span = x >= lo - kHalfRoad && x <= hi + kHalfRoad;
  const bool on_v = v_span && adx <= kHalfRoad;
  const bool on_h = h_span && ady <= kHalfRoad;

  if (on_v || on_h) {
    if (adx <= kHalfRoad && ady <= kHalfRoad) return GroundClass::kRoad;  // intersection square
    // On an arm: `across` from the road axis, `along` from the nearest node's axis.
    const bool vertical = on_v;
    const double across = vertical ? dx : dy;
    const double along = vertical ? dy : dx;
    const double a = std::abs(across), l = std::abs(along);
    const int node = j * g + i;
    if (l >= kCrosswalkNear && l <= kCrosswalkFar && a <= kLaneWidth) {
      // Zebra stripes 0.5 m wide, parallel to the traffic.
      const int stripe = static_cast<int>(std::floor((across + kLaneWidth) / 0.5));
      return stripe % 2 == 0 ? GroundClass::kWhiteLine : GroundClass::kRoad;
    }
    if (l >= kStopLine && l <= kStopLine + 0.4 && a <= kLaneWidth && NodeDegree(node) >= 3) {
      // Only across the lane that approaches this node (see the header's lane placement).
      const double side = p_.right_hand ? 1.0 : -1.0;
      const bool approach = vertical ? across * side * along < 0 : across * side * along > 0;
      if (approach) return GroundClass::kWhiteLine;
    }
    if (l > kStopLine + 0.4) {
      if (a >= 0.06 && a <= 0.20) return GroundClass::kYellowLine;
      if (a >= kLaneWidth - 0.08 && a <= kLaneWidth + 0.08) return GroundClass::kWhiteLine;
    }
    return a > kLaneWidth ? GroundClass::kParking : GroundClass::kRoad;
  }

  const double outer = kHalfRoad + kSidewalkWidth;
  const bool v_walk = y >= lo - outer && y <= hi + outer && adx <= outer;
  const bool h_walk = x >= lo - outer && x <= hi + outer && ady <= outer;
  if (v_walk || h_walk) {
    const bool curb = (v_walk && adx < kHalfRoad + 0.25) || (h_walk && ady < kHalfRoad + 0.25);
    return curb ? GroundClass::kCurb : GroundClass::kSidewalk;
  }
  return GroundClass::kGrass;
}

bool RoadNetwork::IsDrivable(double x, double y) const {
  switch (GroundAt(x, y)) {
    case GroundClass::kRoad:
    case GroundClass::kParking:
    case GroundClass::kWhiteLine:
    case GroundClass::kYellowLine: return true;
    default: return false;
  }
}

bool RoadNetwork::LightOpen(int node, const Vec2& dir, double t) const {
  if (NodeDegree(node) < 3) return true;
  const double offset = node < static_cast<int>(p_.light_offsets.size()) ? p_.light_offsets[node] : 0;
  double phase = std::fmod(t + offset, kLightCycle);
  if (phase < 0) phase += kLightCycle;
  // East-west green, all red, north-south green, all red.
  const bool east_west = std::abs(dir.x()) > std::abs(dir.y());
  if (east_west) return phase < 8.5;
  return phase >= 10.0 && phase < 18.5;
}

std::vector<ParkingSlot> RoadNetwork::ParkingSlots() const {
  std::vector<ParkingSlot> slots;
  const double side = p_.right_hand ? 1.0 : -1.0;
  constexpr double kSlot = 6.5;
  // Keep clear of the crosswalk and stop line at both ends of the lane.
  const double clear = kStopLine + 2.0 - kHalfRoad;
  for (size_t li = 0; li < lanes_.size(); ++li) {
    const Lane& lane = lanes_[li];
    for (double o = clear + kSlot / 2; o <= lane.length - clear - kSlot / 2; o += kSlot) {
      const Vec2 c = lane.start + lane.dir * o + side * lane.right * (kLaneWidth / 2 + kParkingWidth / 2);
      slots.push_back({c, std::atan2(lane.dir.y(), lane.dir.x()), static_cast<int>(li)});
    }
  }
  return slots;
}

std::vector<Vec2> RoadNetwork::BlockLoop(int i, int j, double inset) const {
  const double x0 = AxisX(i) + inset, x1 = AxisX(i + 1) - inset;
  const double y0 = AxisY(j) + inset, y1 = AxisY(j + 1) - inset;
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1), Vec2(x0, y0)};
}

}  // namespace tbp::synthetic
