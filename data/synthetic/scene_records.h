// The table rows of one synthetic scene, as scene_writer.cc's steps add them: its log, its
// calibrated sensors, samples, sample_data rows with their ego poses, the instances with their
// sample_annotation chains and the scene record, and the tokens and prev/next links between
// them. Its own unit so that the writer holds the simulation and the sensors, and this one what
// nuScenes' schema asks of each row; only scene_writer.cc uses it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "data/synthetic/agents.h"
#include "data/synthetic/camera_rig.h"
#include "data/synthetic/renderer.h"
#include "data/synthetic/road_network.h"
#include "data/synthetic/scene_writer.h"
#include "data/synthetic/tables.h"
#include "data/synthetic/tokens.h"
#include "data/synthetic/traffic_sim.h"

namespace tbp::synthetic {

// What the steps of WriteScene share: its inputs, the location's network and the scene index,
// the first key of every token.
struct SceneContext {
  const SceneSpec& spec;
  const std::vector<CameraModel>& rig;
  const std::string& dataroot;
  const TokenFactory& tokens;
  NuScenesTables& tables;
  const RoadNetwork& net;
  uint64_t si;
};

// The scene's sensors in channel order (the cameras, then LIDAR_TOP) and the logfile name that
// their files carry.
struct SensorSet {
  std::string logfile;
  std::vector<std::string> channels;
  std::vector<Eigen::Isometry3d> sensor_to_ego;
  std::vector<std::string> calib_tokens;
};

// What the sensors see at one instant: its time, the ego's state and pose, and the boxes
// around the ego.
struct Instant {
  int64_t ts;
  AgentState ego;
  Eigen::Isometry3d ego_to_global;
  std::vector<SceneBox> boxes;
};

// One sample_data row's place: its token, its sample, its neighbours on the channel's chain
// ("" at the scene's ends), and whether it is a key frame.
struct ChainLinks {
  std::string token, sample, prev, next;
  bool key_frame;
};

// One sample_annotation row, before the instance chains link it.
struct AnnotationRow {
  int agent, sample;
  Box3 box;
  std::vector<std::string> attributes;
  std::string visibility;
  int lidar_pts, radar_pts;
};

// Keyframe k's sample token; empty outside the scene, which ends the prev/next chain.
std::string SampleToken(const SceneContext& ctx, int k);

// The timestamps of channel c's sweeps between keyframes k and k + 1: none without sweeps or
// outside the scene. Their jitter comes from a stream of their own, derived from the scene, the
// channel and the interval, so key frames draw exactly what they draw without sweeps.
std::vector<int64_t> SweepTimes(const SceneContext& ctx, int k, size_t c);

// A sweep's ego_pose token, from its channel and timestamp (unique along the channel), in a
// token kind of its own: the keyframes' tokens do not move.
std::string SweepPoseToken(const SceneContext& ctx, size_t c, int64_t ts);

// Keyframe k's place on channel c's chain: between the last sweep before it and the first
// after it, or its neighbouring keyframes when there are no sweeps.
ChainLinks KeyframeLinks(const SceneContext& ctx, int k, size_t c);

// Sweep j of `times` (channel c, between keyframes k and k + 1): it belongs to the sample that
// follows it, keyframe k + 1, and sits between its neighbours on the chain.
ChainLinks SweepLinks(const SceneContext& ctx, int k, size_t c, const std::vector<int64_t>& times, size_t j);

// The log record (one log per scene, as most nuScenes scenes come from separate logs); returns
// its token and sets *logfile, which names the sensor files.
std::string AddLog(const SceneContext& ctx, std::string* logfile);

// Fills the channels of `sensors`, adds their calibrated_sensor records and creates their
// samples/ folders (and sweeps/ ones, with sweeps).
void AddCalibratedSensors(const SceneContext& ctx, SensorSet* sensors);

// Keyframe k's sample record, linked to its neighbours.
void AddSample(const SceneContext& ctx, int k, int64_t ts);

// Channel c's sample_data record at `at`, placed by `links`, and the ego_pose row of its own
// (token `pose_token`) that it points to, at the same instant.
void AddSampleData(const SceneContext& ctx, const SensorSet& sensors, const Instant& at, size_t c,
                   const std::string& pose_token, const ChainLinks& links, const std::string& rel);

// Instances and their annotation chains, in agent index order; returns the number of instances.
int AddInstances(const SceneContext& ctx, const std::vector<Agent>& agents, const std::vector<AnnotationRow>& rows);

// The scene record, whose description summarises the world; returns its token.
std::string AddSceneRecord(const SceneContext& ctx, const std::vector<Agent>& agents, const std::string& log_token);

}  // namespace tbp::synthetic
