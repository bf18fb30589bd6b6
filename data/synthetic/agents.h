// Agents: who lives in a scene, what they look like, and how they intend to move.
//
// Contract: SpawnAgents() places, for one scene, the ego (always index 0, never annotated),
// driving vehicles on lanes, parked vehicles and a few traffic cones / barriers on the parking
// strips, and pedestrians on the sidewalk loops of the inner blocks. Categories are nuScenes
// names with realistic mean sizes (w, l, h, jittered a few percent); colours vary per instance.
// Each moving agent gets a route long enough for the whole scene and its behaviour events
// (speed changes, stops, standing). A pure function of the network, the parameters and the rng.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "data/synthetic/route.h"

namespace tbp::synthetic {

enum class AgentKind { kEgo, kDriving, kParked, kPedestrian, kStatic };
// How the renderer paints a box (windows, wheels) and how lidar intensity looks.
enum class BodyStyle { kCar, kTruck, kBus, kCycle, kPedestrian, kCone, kBarrier };

struct Agent {
  AgentKind kind = AgentKind::kDriving;
  std::string category;  // nuScenes category name
  BodyStyle style = BodyStyle::kCar;
  Vec3 wlh = Vec3::Ones();
  std::array<uint8_t, 3> bgr = {128, 128, 128};

  // Static agents (parked, cones, barriers) sit here; moving ones start here.
  Vec2 xy = Vec2::Zero();
  double yaw = 0;

  // Moving agents: the route and behaviour.
  Route route;
  double s0 = 0;                          // start arc length on the route
  double v0 = 0;                          // start speed, m/s
  double v_min = 0, v_max = 0;            // range of desired speeds
  double stop_start = -1, stop_end = -1;  // a planned stop (vehicles) or standing (pedestrians)
};

struct SpawnParams {
  double duration_s = 20;          // scene length, so routes are long enough
  double vehicles_per_100m = 3.5;  // driving vehicles per 100 m of lane
  double parked_fraction = 0.2;    // fraction of parking slots taken
  int pedestrians_per_block = 4;
};

std::vector<Agent> SpawnAgents(const RoadNetwork& net, const SpawnParams& params, Rng& rng);

}  // namespace tbp::synthetic
