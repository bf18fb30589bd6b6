#include "data/synthetic/route.h"

#include <cmath>

namespace tbp::synthetic {
namespace {

double Cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

// The next lane after `lane` at its end node: straight more often than turning.
int ChooseNext(const RoadNetwork& net, const Lane& lane, double turn_share, Rng& rng, bool* turned) {
  std::vector<int> options;
  std::vector<double> weights;
  for (int next : net.OutgoingLanes(lane.to_node)) {
    const Lane& n = net.lanes()[next];
    if (n.to_node == lane.from_node) continue;  // no U-turns
    options.push_back(next);
    weights.push_back(lane.dir.dot(n.dir) > 0.5 ? 1.0 - turn_share : turn_share / 2);
  }
  const int k = rng.Weighted(weights);
  *turned = net.lanes()[options[k]].dir.dot(lane.dir) < 0.5;
  return options[k];
}

}  // namespace

Route BuildLaneRoute(const RoadNetwork& net, int first_lane, double min_length, Rng& rng, double turn_share) {
  Route route;
  int li = first_lane;
  route.path.Append(net.lanes()[li].start);
  while (true) {
    const Lane& lane = net.lanes()[li];
    route.path.Append(lane.end);
    route.gates.push_back({route.path.Length(), lane.to_node, lane.dir});
    if (route.path.Length() >= min_length) break;
    bool turned = false;
    const int next = ChooseNext(net, lane, turn_share, rng, &turned);
    const Lane& out = net.lanes()[next];
    if (turned) {
      ++route.turns;
      // Control point where the incoming and outgoing lane lines meet:
      // lane.end + a * dir_in = out.start - b * dir_out.
      const Vec2 d = out.start - lane.end;
      const double det = Cross(lane.dir, out.dir);
      const double a = Cross(d, out.dir) / det;
      const Vec2 c = lane.end + a * lane.dir;
      constexpr int kSteps = 12;
      for (int k = 1; k < kSteps; ++k) {
        const double t = static_cast<double>(k) / kSteps;
        route.path.Append((1 - t) * (1 - t) * lane.end + 2 * (1 - t) * t * c + t * t * out.start);
      }
    }
    route.path.Append(out.start);
    li = next;
  }
  return route;
}

Route BuildLoopRoute(const std::vector<Vec2>& loop, bool reverse, double start_fraction, double min_length) {
  std::vector<Vec2> pts = loop;
  if (reverse) pts.assign(loop.rbegin(), loop.rend());
  Polyline once;
  for (const Vec2& p : pts) once.Append(p);
  Route route;
  const double perimeter = once.Length();
  const double start = start_fraction * perimeter;
  // Walk from `start` around the loop as many times as needed, sampling corners exactly.
  route.path.Append(once.At(start).xy);
  double walked = 0;
  double s = start;
  while (walked < min_length) {
    // Next corner after s.
    double next = perimeter;
    double acc = 0;
    for (size_t i = 1; i < pts.size(); ++i) {
      acc += (pts[i] - pts[i - 1]).norm();
      if (acc > s + 1e-9) {
        next = acc;
        break;
      }
    }
    route.path.Append(once.At(next).xy);
    walked += next - s;
    s = next >= perimeter - 1e-9 ? 0.0 : next;
  }
  return route;
}

}  // namespace tbp::synthetic
