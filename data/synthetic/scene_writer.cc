#include "data/synthetic/scene_writer.h"

#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data/synthetic/lidar.h"
#include "data/synthetic/scene_records.h"
#include "data/synthetic/sweeps.h"
#include "data/synthetic/traffic_sim.h"
#include "data/synthetic/visibility.h"

namespace tbp::synthetic {
namespace {

using Json = nlohmann::ordered_json;

constexpr double kRenderRange = 150.0;  // boxes farther than this are below a pixel or hazed out

std::vector<std::string> AttributesFor(const Agent& a, double speed) {
  const bool cycle = a.category == "vehicle.bicycle" || a.category == "vehicle.motorcycle";
  switch (a.kind) {
    case AgentKind::kParked: return {cycle ? "cycle.without_rider" : "vehicle.parked"};
    case AgentKind::kDriving:
      if (cycle) return {"cycle.with_rider"};
      return {speed < 0.3 ? "vehicle.stopped" : "vehicle.moving"};
    case AgentKind::kPedestrian: return {speed < 0.3 ? "pedestrian.standing" : "pedestrian.moving"};
    default: return {};
  }
}

// Radar is not simulated; a count that grows with the lidar return, as radar hits do on
// near, large metallic objects, and is zero for what lidar does not see.
int RadarPoints(const Agent& a, int lidar_pts, double dist) {
  if (lidar_pts == 0 || dist > 60) return 0;
  if (a.kind == AgentKind::kPedestrian) return dist < 25 ? 1 : 0;
  if (a.kind == AgentKind::kStatic) return 0;
  return std::min(20, 1 + lidar_pts / 6);
}

Status WriteJpeg(const std::string& path, const cv::Mat& image, int quality) {
  try {
    if (!cv::imwrite(path, image, {cv::IMWRITE_JPEG_QUALITY, quality})) {
      return NotFoundError(StrCat() << "cannot write image " << path);
    }
  } catch (const cv::Exception& e) {
    return InternalError(StrCat() << "writing image " << path << ": " << e.what());
  }
  return OkStatus();
}

// The scene's agents (the ego first) and their states at every keyframe and, with sweeps, at
// every simulation step.
struct World {
  std::vector<Agent> agents;
  KeyframeStates states;
  StepStates steps;
};

// One keyframe: its index and its instant.
struct Keyframe {
  int k;
  Instant at;
};

// What one keyframe's annotations add up to, for its manifest entry.
struct AnnotationCounts {
  int annotations = 0;
  int visible_vehicles = 0;  // vehicles with visibility above "1" (at least 40% seen)
};

// The world in motion: spawns the agents and simulates them, each step on its own stream
// derived from the scene's `rng`. With sweeps or camera delays it also keeps every simulation
// step, for the instants between keyframes.
World SimulateWorld(const SceneContext& ctx, const Rng& rng) {
  World world;
  SpawnParams sp;
  sp.duration_s = ctx.spec.num_samples * kKeyframeIntervalUs / 1e6 + 1.0;
  Rng spawn_rng = rng.Derive("spawn");
  world.agents = SpawnAgents(ctx.net, sp, spawn_rng);
  Rng sim_rng = rng.Derive("sim");
  world.states = Simulate(ctx.net, world.agents, ctx.spec.num_samples, kKeyframeIntervalUs / 1e6, sim_rng,
                          ctx.spec.sweeps || ctx.spec.camera_delays ? &world.steps : nullptr);
  return world;
}

// The boxes of the non-ego agents within render range of the ego when the agents are in
// `states` (the ego first); a box's id is its agent's index.
std::vector<SceneBox> BoxesNearEgo(const std::vector<Agent>& agents, const std::vector<AgentState>& states) {
  const AgentState& ego = states[0];
  std::vector<SceneBox> boxes;
  for (size_t a = 1; a < agents.size(); ++a) {
    const AgentState& st = states[a];
    if ((st.xy - ego.xy).norm() > kRenderRange) continue;
    SceneBox b;
    b.id = static_cast<int>(a);
    b.box.center = Vec3(st.xy.x(), st.xy.y(), agents[a].wlh.z() / 2);
    b.box.yaw = st.yaw;
    b.box.wlh = agents[a].wlh;
    b.bgr = agents[a].bgr;
    b.style = agents[a].style;
    boxes.push_back(b);
  }
  return boxes;
}

// The world as the sensors see it at `ts`, given the agents' states then.
Instant MakeInstant(const World& world, int64_t ts, const std::vector<AgentState>& states) {
  return {ts, states[0], PlanarPose(states[0].xy, states[0].yaw), BoxesNearEgo(world.agents, states)};
}

// Writes channel c's file at `path`: a camera's render (which also feeds `visibility`, if given)
// or the lidar scan (kept in `scan` for the annotations' point counts).
Status CaptureChannel(const SceneContext& ctx, const SensorSet& sensors, const std::vector<CameraRenderer>& renderers,
                      const Instant& at, size_t c, const std::string& path, VisibilityAccumulator* visibility,
                      LidarScan* scan) {
  if (c < ctx.rig.size()) {
    const RenderOutput out = renderers[c].Render(at.ego_to_global, at.boxes);
    if (visibility) visibility->AddCamera(out);
    return WriteJpeg(path, out.image, ctx.spec.jpeg_quality);
  }
  *scan = ScanLidar(at.ego_to_global * sensors.sensor_to_ego[c], at.boxes, &ctx.net);
  return WritePcdBin(path, *scan);
}

// "<folder>/<CHANNEL>/<logfile>__<CHANNEL>__<ts>.<ext>": the file of channel c at `ts`, under
// samples/ for key frames and sweeps/ for the others.
std::string SensorFileName(const SceneContext& ctx, const SensorSet& sensors, size_t c, int64_t ts, bool key_frame) {
  const std::string& ch = sensors.channels[c];
  return std::string(key_frame ? "samples/" : "sweeps/") + ch + "/" + sensors.logfile + "__" + ch + "__" +
         std::to_string(ts) + (c < ctx.rig.size() ? ".jpg" : ".pcd.bin");
}

// The yaw of camera's optical axis (its z) in the ego frame.
double OpticalAxisYaw(const CameraModel& camera) {
  const Eigen::Vector3d axis = camera.sensor_to_ego.linear().col(2);
  return std::atan2(axis.y(), axis.x());
}

// Every sensor at this keyframe: its file and its records. The cameras fill `visibility`, the
// lidar fills `scan`. With camera delays each camera captures at its own instant.
Status WriteSensors(const SceneContext& ctx, const SensorSet& sensors, const World& world,
                    const std::vector<CameraRenderer>& renderers, const Keyframe& kf, VisibilityAccumulator* visibility,
                    LidarScan* scan) {
  for (size_t c = 0; c < sensors.channels.size(); ++c) {
    const bool delayed = ctx.spec.camera_delays && c < ctx.rig.size();
    const int64_t ts = kf.at.ts + (delayed ? CameraDelayUs(OpticalAxisYaw(ctx.rig[c])) : 0);
    const Instant at = delayed ? MakeInstant(world, ts, world.steps.At(ts - ctx.spec.start_timestamp_us)) : kf.at;
    const std::string rel = SensorFileName(ctx, sensors, c, ts, true);
    TBP_RETURN_IF_ERROR(CaptureChannel(ctx, sensors, renderers, at, c, ctx.dataroot + "/" + rel, visibility, scan));
    AddSampleData(ctx, sensors, at, c, ctx.tokens.Make("ego_pose", ctx.si, kf.k, c), KeyframeLinks(ctx, kf.k, c), rel);
  }
  return OkStatus();
}

// One sweep to capture: its channel, its place among the channel's sweeps of the interval,
// what the sensor sees then and the file it goes to.
struct SweepCapture {
  size_t c, j;
  Instant at;
  std::string rel;
};

// Every sensor's sweeps between keyframes k and k + 1: each one rendered or scanned at its own
// instant, with its sample_data and ego_pose rows; counted in result->sweeps and sweep_images.
// The captures are independent (the renderers and the scan only read the world, and each writes
// its own file), so they run in parallel, which the renderer's own row loops cannot fill with
// small images; the rows are added afterwards in channel and time order, so the tables do not
// depend on the schedule.
Status WriteSweeps(const SceneContext& ctx, const SensorSet& sensors, const World& world,
                   const std::vector<CameraRenderer>& renderers, int k, SceneResult* result) {
  std::vector<std::vector<int64_t>> times(sensors.channels.size());
  std::vector<SweepCapture> captures;
  for (size_t c = 0; c < sensors.channels.size(); ++c) {
    times[c] = SweepTimes(ctx, k, c);
    for (size_t j = 0; j < times[c].size(); ++j) {
      const int64_t ts = times[c][j];
      captures.push_back({c, j, MakeInstant(world, ts, world.steps.At(ts - ctx.spec.start_timestamp_us)),
                          SensorFileName(ctx, sensors, c, ts, false)});
    }
  }
  std::vector<Status> status(captures.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(captures.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      const SweepCapture& s = captures[i];
      LidarScan scan;
      status[i] = CaptureChannel(ctx, sensors, renderers, s.at, s.c, ctx.dataroot + "/" + s.rel, nullptr, &scan);
    }
  });
  for (size_t i = 0; i < captures.size(); ++i) {
    TBP_RETURN_IF_ERROR(status[i]);
    const SweepCapture& s = captures[i];
    AddSampleData(ctx, sensors, s.at, s.c, SweepPoseToken(ctx, s.c, s.at.ts), SweepLinks(ctx, k, s.c, times[s.c], s.j),
                  s.rel);
    ++result->sweeps;
    result->sweep_images += s.c < ctx.rig.size();
  }
  return OkStatus();
}

// Annotation rows for every box near the ego, seen or not (visibility says how well).
AnnotationCounts AddAnnotationRows(const World& world, const Keyframe& kf, const VisibilityAccumulator& visibility,
                                   const LidarScan& scan, std::vector<AnnotationRow>* rows) {
  const Eigen::Isometry3d global_to_ego = kf.at.ego_to_global.inverse();
  AnnotationCounts counts;
  for (const SceneBox& b : kf.at.boxes) {
    const Vec3 local = global_to_ego * b.box.center;
    if (std::abs(local.x()) > kAnnotationRange || std::abs(local.y()) > kAnnotationRange) continue;
    const Agent& agent = world.agents[b.id];
    const auto hit = scan.hits.find(b.id);
    const int lidar_pts = hit == scan.hits.end() ? 0 : hit->second;
    AnnotationRow row{b.id,
                      kf.k,
                      b.box,
                      AttributesFor(agent, world.states[kf.k][b.id].speed),
                      visibility.Token(b.id),
                      lidar_pts,
                      RadarPoints(agent, lidar_pts, local.head<2>().norm())};
    if (agent.category.rfind("vehicle", 0) == 0 && row.visibility != "1") ++counts.visible_vehicles;
    rows->push_back(std::move(row));
    ++counts.annotations;
  }
  return counts;
}

// Keyframe k: its sample record, its sensor files and records, its annotation rows (written
// later, as instance chains) and its manifest entry.
Status WriteKeyframe(const SceneContext& ctx, const SensorSet& sensors, const World& world,
                     const std::vector<CameraRenderer>& renderers, int k, std::vector<AnnotationRow>* rows,
                     Json* manifest) {
  const int64_t ts = ctx.spec.start_timestamp_us + k * kKeyframeIntervalUs;
  const Keyframe kf{k, MakeInstant(world, ts, world.states[k])};
  AddSample(ctx, k, ts);

  VisibilityAccumulator visibility;
  LidarScan scan;
  TBP_RETURN_IF_ERROR(WriteSensors(ctx, sensors, world, renderers, kf, &visibility, &scan));
  const AnnotationCounts counts = AddAnnotationRows(world, kf, visibility, scan, rows);
  manifest->push_back({{"sample_token", SampleToken(ctx, k)},
                       {"timestamp", ts},
                       {"num_annotations", counts.annotations},
                       {"num_visible_vehicles", counts.visible_vehicles},
                       {"lidar_points", static_cast<int64_t>(scan.size())}});
  return OkStatus();
}

}  // namespace

StatusOr<SceneResult> WriteScene(const SceneSpec& spec, const std::vector<CameraModel>& rig,
                                 const std::string& dataroot, const TokenFactory& tokens, NuScenesTables& tables) {
  const RoadNetwork& net = *spec.location->net;
  const SceneContext ctx{spec, rig, dataroot, tokens, tables, net, static_cast<uint64_t>(spec.index)};
  Rng rng = Rng(spec.seed).Derive("scene", ctx.si);
  SceneResult result;

  SensorSet sensors;
  result.log_token = AddLog(ctx, &sensors.logfile);
  AddCalibratedSensors(ctx, &sensors);
  const World world = SimulateWorld(ctx, rng);
  std::vector<CameraRenderer> renderers;
  for (const CameraModel& cam : rig) renderers.emplace_back(cam, &net);

  std::vector<AnnotationRow> rows;
  result.manifest = Json::array();
  for (int k = 0; k < spec.num_samples; ++k) {
    TBP_RETURN_IF_ERROR(WriteKeyframe(ctx, sensors, world, renderers, k, &rows, &result.manifest));
    TBP_RETURN_IF_ERROR(WriteSweeps(ctx, sensors, world, renderers, k, &result));
  }

  result.instances = AddInstances(ctx, world.agents, rows);
  result.annotations = static_cast<int>(rows.size());
  result.samples = spec.num_samples;
  result.scene_token = AddSceneRecord(ctx, world.agents, result.log_token);
  return result;
}

}  // namespace tbp::synthetic
