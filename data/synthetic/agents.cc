#include "data/synthetic/agents.h"

#include <algorithm>
#include <cmath>

namespace tbp::synthetic {
namespace {

struct VehicleType {
  const char* category;
  double weight;  // share among driving vehicles
  double parked_weight;
  Vec3 wlh;  // nuScenes-like mean size
  BodyStyle style;
  double v_min, v_max;
};

// Mean sizes close to the nuScenes per-class averages (w, l, h in metres).
const VehicleType kVehicles[] = {
    {"vehicle.car", 0.70, 0.86, {1.95, 4.62, 1.73}, BodyStyle::kCar, 6.0, 13.0},
    {"vehicle.truck", 0.10, 0.07, {2.50, 7.20, 3.00}, BodyStyle::kTruck, 5.0, 10.0},
    {"vehicle.bus.rigid", 0.05, 0.0, {2.94, 11.2, 3.47}, BodyStyle::kBus, 5.0, 9.0},
    {"vehicle.construction", 0.02, 0.0, {2.80, 6.40, 3.10}, BodyStyle::kTruck, 3.0, 6.0},
    {"vehicle.emergency.police", 0.02, 0.02, {2.00, 5.00, 1.80}, BodyStyle::kCar, 7.0, 14.0},
    {"vehicle.motorcycle", 0.05, 0.0, {0.77, 2.11, 1.47}, BodyStyle::kCycle, 7.0, 13.0},
    {"vehicle.bicycle", 0.06, 0.05, {0.60, 1.70, 1.28}, BodyStyle::kCycle, 3.0, 6.0},
};

// Car paints (BGR): white, black, silver, grey, red, blue, dark blue, green, beige, yellow.
const std::array<uint8_t, 3> kPaints[] = {{225, 225, 222}, {35, 33, 30},  {175, 172, 168}, {110, 108, 105},
                                          {40, 35, 170},   {150, 80, 30}, {90, 40, 25},    {60, 95, 45},
                                          {150, 185, 200}, {40, 190, 230}};
const std::array<uint8_t, 3> kClothes[] = {{40, 40, 40},  {140, 60, 30}, {50, 50, 160}, {180, 180, 180},
                                           {60, 120, 60}, {30, 90, 140}, {120, 40, 120}};

std::array<uint8_t, 3> Jitter(const std::array<uint8_t, 3>& c, Rng& rng) {
  std::array<uint8_t, 3> out;
  const int shift = rng.UniformInt(-14, 14);
  for (int k = 0; k < 3; ++k) {
    out[k] = static_cast<uint8_t>(std::clamp(c[k] + shift + rng.UniformInt(-6, 6), 0, 255));
  }
  return out;
}

Vec3 JitterSize(const Vec3& wlh, Rng& rng) {
  return Vec3(wlh.x() * std::clamp(rng.Normal(1, 0.04), 0.9, 1.1),
              wlh.y() * std::clamp(rng.Normal(1, 0.05), 0.88, 1.12),
              wlh.z() * std::clamp(rng.Normal(1, 0.04), 0.9, 1.1));
}

Agent MakeVehicle(const VehicleType& t, AgentKind kind, Rng& rng) {
  Agent a;
  a.kind = kind;
  a.category = t.category;
  a.style = t.style;
  a.wlh = JitterSize(t.wlh, rng);
  a.v_min = t.v_min;
  a.v_max = t.v_max;
  if (t.style == BodyStyle::kBus) {
    a.bgr = Jitter(rng.Bernoulli(0.5) ? std::array<uint8_t, 3>{40, 40, 190} : std::array<uint8_t, 3>{90, 150, 60}, rng);
  } else if (std::string(t.category) == "vehicle.construction") {
    a.bgr = Jitter({20, 150, 230}, rng);
  } else if (std::string(t.category) == "vehicle.emergency.police") {
    a.bgr = Jitter({120, 40, 20}, rng);
  } else {
    a.bgr = Jitter(kPaints[rng.UniformInt(0, 9)], rng);
  }
  return a;
}

int PickVehicle(Rng& rng, bool parked) {
  std::vector<double> w;
  for (const auto& t : kVehicles) w.push_back(parked ? t.parked_weight : t.weight);
  return rng.Weighted(w);
}

// A planned stop: some vehicles pause in their lane (waiting, delivering), some pedestrians
// stand still for a while.
void MaybePlanStop(Agent& a, double p, double min_len, double max_len, double duration, Rng& rng) {
  if (!rng.Bernoulli(p)) return;
  a.stop_start = rng.Uniform(0, duration);
  a.stop_end = a.stop_start + rng.Uniform(min_len, max_len);
}

// The agents spawned so far and the lane places that vehicles hold, to keep them apart at t = 0.
struct Placement {
  explicit Placement(size_t num_lanes) : taken(num_lanes) {}
  std::vector<Agent> agents;
  std::vector<std::vector<double>> taken;  // per lane, the offsets of the vehicles placed on it
};

// Whether offset `o` of `lane` is at least `gap` from every vehicle already placed there.
bool FreeAt(const Placement& placed, int lane, double o, double gap) {
  for (double t : placed.taken[lane]) {
    if (std::abs(t - o) < gap) return false;
  }
  return true;
}

// Puts a vehicle at offset `o` of `lane` with a route from there long enough for the scene.
void PlaceOnLane(const RoadNetwork& net, const SpawnParams& params, Agent a, int lane, double o, Rng& rng,
                 Placement& placed) {
  const double route_len = o + a.v_max * params.duration_s * 1.2 + 60.0;
  // The ego turns more often than traffic does, so short scenes still contain turns.
  a.route = BuildLaneRoute(net, lane, route_len, rng, a.kind == AgentKind::kEgo ? 0.7 : 0.45);
  a.s0 = o;
  a.xy = a.route.path.At(o).xy;
  a.yaw = a.route.path.At(o).yaw;
  placed.taken[lane].push_back(o);
  placed.agents.push_back(std::move(a));
}

// The ego: a compact car (nuScenes' Renault Zoe is about 1.73 x 4.08 m).
void SpawnEgo(const RoadNetwork& net, const SpawnParams& params, Rng& rng, Placement& placed) {
  const auto& lanes = net.lanes();
  Agent ego;
  ego.kind = AgentKind::kEgo;
  ego.category = "vehicle.car";
  ego.wlh = Vec3(1.73, 4.08, 1.56);
  ego.v_min = 4.0;
  ego.v_max = 13.0;
  const int lane = rng.UniformInt(0, static_cast<int>(lanes.size()) - 1);
  // Start in the second half of a lane: the first intersection comes early in the scene.
  const double o = rng.Uniform(lanes[lane].length * 0.4, std::max(4.0, lanes[lane].length - 15.0));
  ego.v0 = rng.Uniform(3.0, 10.0);
  MaybePlanStop(ego, 0.25, 2.0, 4.0, params.duration_s, rng);
  PlaceOnLane(net, params, std::move(ego), lane, o, rng, placed);
}

// Driving vehicles, a random number per lane around its expected density; a draw too close to
// a vehicle already there is dropped.
void SpawnDrivingVehicles(const RoadNetwork& net, const SpawnParams& params, Rng& rng, Placement& placed) {
  const auto& lanes = net.lanes();
  for (size_t li = 0; li < lanes.size(); ++li) {
    const double expected = lanes[li].length * params.vehicles_per_100m / 100.0;
    const int n = static_cast<int>(std::floor(expected * rng.Uniform(0.5, 1.5) + rng.Uniform()));
    for (int k = 0; k < n; ++k) {
      const double o = rng.Uniform(2.0, lanes[li].length - 2.0);
      if (!FreeAt(placed, static_cast<int>(li), o, 14.0)) continue;
      Agent a = MakeVehicle(kVehicles[PickVehicle(rng, false)], AgentKind::kDriving, rng);
      a.v0 = rng.Uniform(0.4, 1.0) * rng.Uniform(a.v_min, a.v_max);
      MaybePlanStop(a, 0.12, 3.0, 8.0, params.duration_s, rng);
      PlaceOnLane(net, params, std::move(a), static_cast<int>(li), o, rng, placed);
    }
  }
}

// A parked vehicle in `slot`, slightly off its centre and heading.
Agent MakeParkedVehicle(const ParkingSlot& slot, Rng& rng) {
  const VehicleType& t = kVehicles[PickVehicle(rng, true)];
  Agent a = MakeVehicle(t, AgentKind::kParked, rng);
  a.xy = slot.xy + Vec2(std::cos(slot.yaw), std::sin(slot.yaw)) * rng.Uniform(-0.6, 0.6);
  a.yaw = slot.yaw + rng.Normal(0, 0.02);
  return a;
}

// A traffic cone `c` (-1, 0 or 1) of a work zone, 2 m apart along the strip.
Agent MakeCone(const ParkingSlot& slot, const Vec2& along, int c, Rng& rng) {
  Agent cone;
  cone.kind = AgentKind::kStatic;
  cone.category = "movable_object.trafficcone";
  cone.style = BodyStyle::kCone;
  cone.wlh = JitterSize(Vec3(0.41, 0.41, 1.07), rng);
  cone.bgr = Jitter({30, 100, 240}, rng);
  cone.xy = slot.xy + along * (2.0 * c);
  cone.yaw = slot.yaw;
  return cone;
}

// A barrier across the strip at `slot`.
Agent MakeBarrier(const ParkingSlot& slot, Rng& rng) {
  Agent b;
  b.kind = AgentKind::kStatic;
  b.category = "movable_object.barrier";
  b.style = BodyStyle::kBarrier;
  b.wlh = JitterSize(Vec3(2.2, 0.5, 0.98), rng);
  b.bgr = Jitter({200, 200, 205}, rng);
  b.xy = slot.xy;
  b.yaw = slot.yaw;
  return b;
}

// A small work zone: three cones along the strip, or one barrier across it.
void AddWorkZone(const ParkingSlot& slot, Rng& rng, std::vector<Agent>& agents) {
  const Vec2 along(std::cos(slot.yaw), std::sin(slot.yaw));
  if (rng.Bernoulli(0.6)) {
    for (int c = -1; c <= 1; ++c) agents.push_back(MakeCone(slot, along, c, rng));
  } else {
    agents.push_back(MakeBarrier(slot, rng));
  }
}

// Parked vehicles, cones and barriers on the parking strips: one draw per slot decides which,
// if any.
void SpawnStripObjects(const RoadNetwork& net, const SpawnParams& params, Rng& rng, std::vector<Agent>& agents) {
  for (const ParkingSlot& slot : net.ParkingSlots()) {
    const double r = rng.Uniform();
    if (r < params.parked_fraction) {
      agents.push_back(MakeParkedVehicle(slot, rng));
    } else if (r < params.parked_fraction + 0.03) {
      AddWorkZone(slot, rng, agents);
    }
  }
}

// A pedestrian walking the sidewalk loop of block (i, j), about `walk_centre` from the road axes.
Agent MakePedestrian(const RoadNetwork& net, const SpawnParams& params, int i, int j, double walk_centre, Rng& rng) {
  Agent p;
  p.kind = AgentKind::kPedestrian;
  p.category = "human.pedestrian.adult";
  p.style = BodyStyle::kPedestrian;
  p.wlh = JitterSize(Vec3(0.67, 0.73, 1.75), rng);
  p.bgr = Jitter(kClothes[rng.UniformInt(0, 6)], rng);
  p.v_min = 0.9;
  p.v_max = 1.7;
  p.v0 = rng.Uniform(p.v_min, p.v_max);
  const double inset = walk_centre + rng.Uniform(-1.0, 1.0);
  p.route = BuildLoopRoute(net.BlockLoop(i, j, inset), rng.Bernoulli(0.5), rng.Uniform(),
                           p.v_max * params.duration_s * 1.2 + 10.0);
  p.s0 = 0;
  p.xy = p.route.path.At(0).xy;
  p.yaw = p.route.path.At(0).yaw;
  MaybePlanStop(p, 0.3, 2.0, 8.0, params.duration_s, rng);
  return p;
}

// Pedestrians walking around the inner blocks on the sidewalk, a random number per block.
void SpawnPedestrians(const RoadNetwork& net, const SpawnParams& params, Rng& rng, std::vector<Agent>& agents) {
  const double walk_centre = RoadNetwork::kHalfRoad + RoadNetwork::kSidewalkWidth / 2;
  for (int j = 0; j + 1 < net.grid(); ++j) {
    for (int i = 0; i + 1 < net.grid(); ++i) {
      const int n = rng.UniformInt(std::max(0, params.pedestrians_per_block - 2), params.pedestrians_per_block + 2);
      for (int k = 0; k < n; ++k) agents.push_back(MakePedestrian(net, params, i, j, walk_centre, rng));
    }
  }
}

}  // namespace

std::vector<Agent> SpawnAgents(const RoadNetwork& net, const SpawnParams& params, Rng& rng) {
  // The order of the steps is the order of the draws and of the agents (the ego is index 0).
  Placement placed(net.lanes().size());
  SpawnEgo(net, params, rng, placed);
  SpawnDrivingVehicles(net, params, rng, placed);
  SpawnStripObjects(net, params, rng, placed.agents);
  SpawnPedestrians(net, params, rng, placed.agents);
  return std::move(placed.agents);
}

}  // namespace tbp::synthetic
