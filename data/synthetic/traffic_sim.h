// TrafficSim: moves the agents of one scene through time.
//
// Contract: a fixed-step (0.1 s) kinematic model along each agent's route. Vehicles (the ego
// included) accelerate towards a desired speed that changes every few seconds, follow the
// vehicle ahead in their lane (a braking-distance gap), stop at red lights before the stop
// line unless they are too close to stop, and make their planned stops; pedestrians walk their
// loop and sometimes stand. Static agents never move. Positions are integrated from speeds, so
// tracks are velocity-consistent. Simulate() returns the state of every agent at each keyframe.
#pragma once

#include <vector>

#include "data/synthetic/agents.h"

namespace tbp::synthetic {

struct AgentState {
  Vec2 xy = Vec2::Zero();
  double yaw = 0;
  double speed = 0;  // m/s along the heading
};

// States[k][a]: agent a at keyframe k (time k * keyframe_dt).
using KeyframeStates = std::vector<std::vector<AgentState>>;

KeyframeStates Simulate(const RoadNetwork& net, const std::vector<Agent>& agents, int num_keyframes, double keyframe_dt,
                        Rng& rng);

}  // namespace tbp::synthetic
