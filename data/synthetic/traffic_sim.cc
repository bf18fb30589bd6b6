#include "data/synthetic/traffic_sim.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tbp::synthetic {
namespace {

constexpr double kDt = 0.1;            // kSimStepUs in seconds
constexpr double kAccel = 2.0;         // m/s^2, comfortable acceleration
constexpr double kComfortBrake = 3.0;  // m/s^2, used to plan stops
constexpr double kMaxBrake = 8.0;      // m/s^2, what the model may apply
constexpr double kMinGap = 2.5;        // m between bumpers when queued

bool Moves(const Agent& a) {
  return a.kind == AgentKind::kEgo || a.kind == AgentKind::kDriving || a.kind == AgentKind::kPedestrian;
}
bool IsVehicle(const Agent& a) { return a.kind == AgentKind::kEgo || a.kind == AgentKind::kDriving; }

// Highest speed from which a stop within `dist` metres is possible at comfortable braking.
double StopSpeed(double dist) { return dist <= 0 ? 0.0 : std::sqrt(2 * kComfortBrake * dist); }

struct Live {
  double s = 0, v = 0, v_des = 0, next_change = 0;
  Vec2 xy;
  double yaw = 0;
};

// What every step of the simulation reads: the network, the agents, and which of them are
// vehicles (the ones a vehicle may queue behind).
struct SimWorld {
  const RoadNetwork& net;
  const std::vector<Agent>& agents;
  std::vector<size_t> vehicles;
};

// Every agent at the start: at its spawn place, and for the ones that move their spawn speed,
// a first desired speed and when it first changes (drawn in agent order).
std::vector<Live> StartStates(const std::vector<Agent>& agents, Rng& rng) {
  const size_t n = agents.size();
  std::vector<Live> live(n);
  for (size_t i = 0; i < n; ++i) {
    const Agent& a = agents[i];
    live[i].s = a.s0;
    live[i].v = Moves(a) ? a.v0 : 0.0;
    live[i].v_des = Moves(a) ? rng.Uniform(a.v_min, a.v_max) : 0.0;
    live[i].next_change = rng.Uniform(2.0, 6.0);
    live[i].xy = a.xy;
    live[i].yaw = a.yaw;
  }
  return live;
}

std::vector<size_t> VehicleIndices(const std::vector<Agent>& agents) {
  std::vector<size_t> vehicles;
  for (size_t i = 0; i < agents.size(); ++i) {
    if (IsVehicle(agents[i])) vehicles.push_back(i);
  }
  return vehicles;
}

// Red lights: stop the front bumper at the stop line (kStopLine - kHalfRoad before the lane
// end), unless braking would have to be harder than the model allows. Returns `v`, lowered to
// what stopping there allows.
double RedLightSpeed(const RoadNetwork& net, const Agent& a, const Live& L, double t, double v) {
  const double half_len = a.wlh.y() / 2;
  for (const RouteGate& g : a.route.gates) {
    const double stop_s = g.s - (RoadNetwork::kStopLine - RoadNetwork::kHalfRoad) - half_len;
    const double dist = stop_s - L.s;
    if (dist < -0.5) continue;  // already past this line
    if (dist > 60) break;
    if (!net.LightOpen(g.node, g.dir, t) && L.v * L.v <= 2 * kMaxBrake * std::max(dist, 0.01)) {
      v = std::min(v, StopSpeed(dist));
    }
    break;  // only the next gate matters
  }
  return v;
}

// The nearest vehicle ahead of vehicle i, heading roughly the same way, in its lane: returns
// `v`, lowered to what keeps kMinGap behind it.
double FollowSpeed(const SimWorld& w, const std::vector<Live>& live, size_t i, double v) {
  const Live& L = live[i];
  const double half_len = w.agents[i].wlh.y() / 2;
  const double c = std::cos(L.yaw), s = std::sin(L.yaw);
  double gap = std::numeric_limits<double>::infinity();
  for (size_t j : w.vehicles) {
    if (j == i) continue;
    const Vec2 d = live[j].xy - L.xy;
    const double ahead = c * d.x() + s * d.y();
    const double lateral = -s * d.x() + c * d.y();
    if (ahead <= 0 || ahead > 50 || std::abs(lateral) > 1.8) continue;
    if (std::cos(live[j].yaw - L.yaw) < 0.5) continue;
    gap = std::min(gap, ahead - half_len - w.agents[j].wlh.y() / 2);
  }
  if (gap < std::numeric_limits<double>::infinity()) v = std::min(v, StopSpeed(gap - kMinGap));
  return v;
}

// Every agent's target speed at time t, from everyone's current positions (0 for those that do
// not move); the movers draw a new desired speed when theirs is due, in agent order.
std::vector<double> TargetSpeeds(const SimWorld& w, std::vector<Live>& live, double t, Rng& rng) {
  const size_t n = w.agents.size();
  std::vector<double> target(n, 0.0);
  for (size_t i = 0; i < n; ++i) {
    const Agent& a = w.agents[i];
    if (!Moves(a)) continue;
    Live& L = live[i];
    if (t >= L.next_change) {
      L.v_des = rng.Uniform(a.v_min, a.v_max);
      L.next_change = t + rng.Uniform(3.0, 7.0);
    }
    double v = L.v_des;
    if (t >= a.stop_start && t < a.stop_end) v = 0.0;
    if (a.kind == AgentKind::kPedestrian) {
      target[i] = v;
      continue;
    }
    v = RedLightSpeed(w.net, a, L, t, v);
    target[i] = FollowSpeed(w, live, i, v);
  }
  return target;
}

// One step: every mover's speed towards its target (within its acceleration and the braking the
// model allows), then its position along its route.
void Advance(const std::vector<Agent>& agents, const std::vector<double>& target, std::vector<Live>& live) {
  for (size_t i = 0; i < agents.size(); ++i) {
    const Agent& a = agents[i];
    if (!Moves(a)) continue;
    Live& L = live[i];
    const double accel = a.kind == AgentKind::kPedestrian ? 1.5 : kAccel;
    if (target[i] > L.v) {
      L.v = std::min(target[i], L.v + accel * kDt);
    } else {
      L.v = std::max(target[i], L.v - kMaxBrake * kDt);
    }
    L.s += L.v * kDt;
    const Polyline::Sample p = a.route.path.At(L.s);
    L.xy = p.xy;
    if (L.v > 0.05) L.yaw = p.yaw;  // keep the heading while standing still
  }
}

}  // namespace

std::vector<AgentState> StepStates::At(int64_t t_us) const {
  if (steps.empty()) return {};
  const int64_t last = static_cast<int64_t>(steps.size()) - 1;
  const int64_t i = std::clamp<int64_t>(t_us / kSimStepUs, 0, last);
  const double f = std::clamp(static_cast<double>(t_us - i * kSimStepUs) / kSimStepUs, 0.0, 1.0);
  if (i == last || f == 0.0) return steps[i];
  const std::vector<AgentState>& a = steps[i];
  const std::vector<AgentState>& b = steps[i + 1];
  std::vector<AgentState> out(a.size());
  for (size_t k = 0; k < a.size(); ++k) {
    out[k].xy = a[k].xy + f * (b[k].xy - a[k].xy);
    out[k].yaw = WrapAngle(a[k].yaw + f * WrapAngle(b[k].yaw - a[k].yaw));
    out[k].speed = a[k].speed + f * (b[k].speed - a[k].speed);
  }
  return out;
}

KeyframeStates Simulate(const RoadNetwork& net, const std::vector<Agent>& agents, int num_keyframes, double keyframe_dt,
                        Rng& rng, StepStates* every_step) {
  const size_t n = agents.size();
  std::vector<Live> live = StartStates(agents, rng);
  const SimWorld world{net, agents, VehicleIndices(agents)};

  KeyframeStates out;
  const int steps_per_key = std::max(1, static_cast<int>(std::lround(keyframe_dt / kDt)));
  const int total_steps = (num_keyframes - 1) * steps_per_key;
  for (int step = 0; step <= total_steps; ++step) {
    const double t = step * kDt;
    if (step % steps_per_key == 0 || every_step) {
      std::vector<AgentState> frame(n);
      for (size_t i = 0; i < n; ++i) frame[i] = {live[i].xy, live[i].yaw, live[i].v};
      if (every_step) every_step->steps.push_back(frame);
      if (step % steps_per_key == 0) out.push_back(std::move(frame));
    }
    if (step == total_steps) break;

    // Speeds first (from the current positions of everyone), then positions.
    const std::vector<double> target = TargetSpeeds(world, live, t, rng);
    Advance(agents, target, live);
  }
  return out;
}

}  // namespace tbp::synthetic
