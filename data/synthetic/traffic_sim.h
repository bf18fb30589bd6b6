// TrafficSim: moves the agents of one scene through time.
//
// Contract: a fixed-step (0.1 s) kinematic model along each agent's route. Vehicles (the ego
// included) accelerate towards a desired speed that changes every few seconds, follow the
// vehicle ahead in their lane (a braking-distance gap), stop at red lights before the stop
// line unless they are too close to stop, and make their planned stops; pedestrians walk their
// loop and sometimes stand. Static agents never move. Positions are integrated from speeds, so
// tracks are velocity-consistent. Simulate() returns the state of every agent at each keyframe
// and, when asked, at every step, which StepStates::At() interpolates for the instants between
// keyframes (the sweeps). Recording the steps draws nothing, so the keyframes stay the same.
#pragma once

#include <cstdint>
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

inline constexpr int64_t kSimStepUs = 100000;  // the model's fixed step, 0.1 s

// Every agent at every step of the simulation: steps[i][a] is agent a at time i * kSimStepUs.
struct StepStates {
  std::vector<std::vector<AgentState>> steps;

  // Every agent at `t_us` after the start, clamped to the simulated span: linear between the two
  // steps around it (yaw along the shorter arc), exactly a step's states at a step's time.
  std::vector<AgentState> At(int64_t t_us) const;
};

// `every_step`, when given, receives the states of every step (the keyframes among them).
KeyframeStates Simulate(const RoadNetwork& net, const std::vector<Agent>& agents, int num_keyframes, double keyframe_dt,
                        Rng& rng, StepStates* every_step = nullptr);

}  // namespace tbp::synthetic
