#include "data/synthetic/scene_writer.h"

#include <cmath>
#include <ctime>
#include <filesystem>
#include <map>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data/synthetic/lidar.h"
#include "data/synthetic/sweeps.h"
#include "data/synthetic/traffic_sim.h"
#include "data/synthetic/visibility.h"

namespace tbp::synthetic {
namespace {

using Json = nlohmann::ordered_json;

constexpr double kRenderRange = 150.0;  // boxes farther than this are below a pixel or hazed out

Json Arr3(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }
Json Quat(const std::array<double, 4>& q) { return Json::array({q[0], q[1], q[2], q[3]}); }

// "n008-2018-08-01-15-16-36-0400" from the scene start (the logfile names of nuScenes).
std::string LogfileName(const Location& loc, int64_t ts_us, std::string* date) {
  const std::time_t local = static_cast<std::time_t>(ts_us / 1000000) + loc.utc_offset_hours * 3600;
  std::tm tm{};
  gmtime_r(&local, &tm);
  char buf[64], day[16];
  std::snprintf(buf, sizeof(buf), "%s-%04d-%02d-%02d-%02d-%02d-%02d%c%02d00", loc.vehicle.c_str(), tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, loc.utc_offset_hours < 0 ? '-' : '+',
                std::abs(loc.utc_offset_hours));
  std::snprintf(day, sizeof(day), "%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
  *date = day;
  return buf;
}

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

struct AnnotationRow {
  int agent, sample;
  Box3 box;
  std::vector<std::string> attributes;
  std::string visibility;
  int lidar_pts, radar_pts;
};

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

// The scene's agents (the ego first) and their states at every keyframe and, with sweeps, at
// every simulation step.
struct World {
  std::vector<Agent> agents;
  KeyframeStates states;
  StepStates steps;
};

// What the sensors see at one instant: its time, the ego's state and pose, and the boxes
// around the ego.
struct Instant {
  int64_t ts;
  AgentState ego;
  Eigen::Isometry3d ego_to_global;
  std::vector<SceneBox> boxes;
};

// One keyframe: its index and its instant.
struct Keyframe {
  int k;
  Instant at;
};

// One sample_data row's place: its token, its sample, its neighbours on the channel's chain
// ("" at the scene's ends), and whether it is a key frame.
struct ChainLinks {
  std::string token, sample, prev, next;
  bool key_frame;
};

// What one keyframe's annotations add up to, for its manifest entry.
struct AnnotationCounts {
  int annotations = 0;
  int visible_vehicles = 0;  // vehicles with visibility above "1" (at least 40% seen)
};

// Keyframe k's sample token; empty outside the scene, which ends the prev/next chain.
std::string SampleToken(const SceneContext& ctx, int k) {
  return k < 0 || k >= ctx.spec.num_samples ? std::string() : ctx.tokens.Make("sample", ctx.si, k);
}

// Channel c's sample_data token at keyframe k; empty outside the scene, as for SampleToken.
std::string SampleDataToken(const SceneContext& ctx, int k, size_t c) {
  return k < 0 || k >= ctx.spec.num_samples ? std::string() : ctx.tokens.Make("sample_data", ctx.si, k, c);
}

// The timestamps of channel c's sweeps between keyframes k and k + 1: none without sweeps or
// outside the scene. Their jitter comes from a stream of their own, derived from the scene, the
// channel and the interval, so key frames draw exactly what they draw without sweeps.
std::vector<int64_t> SweepTimes(const SceneContext& ctx, int k, size_t c) {
  if (!ctx.spec.sweeps || k < 0 || k + 1 >= ctx.spec.num_samples) return {};
  const bool camera = c < ctx.rig.size();
  Rng rng = Rng(ctx.spec.seed).Derive("sweeps", ctx.si).Derive(camera ? ctx.rig[c].channel : "LIDAR_TOP", k);
  return SweepTimestamps(ctx.spec.start_timestamp_us + k * kKeyframeIntervalUs, kKeyframeIntervalUs,
                         camera ? kCameraSweeps : kLidarSweeps, camera ? kCameraJitterUs : 0, rng);
}

// A sweep's sample_data and ego_pose tokens, from its channel and timestamp (unique along the
// channel), in token kinds of their own: the keyframes' tokens do not move.
std::string SweepToken(const SceneContext& ctx, size_t c, int64_t ts) {
  return ctx.tokens.Make("sweep_sample_data", ctx.si, c, static_cast<uint64_t>(ts));
}
std::string SweepPoseToken(const SceneContext& ctx, size_t c, int64_t ts) {
  return ctx.tokens.Make("sweep_ego_pose", ctx.si, c, static_cast<uint64_t>(ts));
}

// Keyframe k's place on channel c's chain: between the last sweep before it and the first
// after it, or its neighbouring keyframes when there are no sweeps.
ChainLinks KeyframeLinks(const SceneContext& ctx, int k, size_t c) {
  const std::vector<int64_t> before = SweepTimes(ctx, k - 1, c), after = SweepTimes(ctx, k, c);
  return {SampleDataToken(ctx, k, c), SampleToken(ctx, k),
          before.empty() ? SampleDataToken(ctx, k - 1, c) : SweepToken(ctx, c, before.back()),
          after.empty() ? SampleDataToken(ctx, k + 1, c) : SweepToken(ctx, c, after.front()), true};
}

// Sweep j of `times` (channel c, between keyframes k and k + 1): it belongs to the sample that
// follows it, keyframe k + 1, and sits between its neighbours on the chain.
ChainLinks SweepLinks(const SceneContext& ctx, int k, size_t c, const std::vector<int64_t>& times, size_t j) {
  return {SweepToken(ctx, c, times[j]), SampleToken(ctx, k + 1),
          j == 0 ? SampleDataToken(ctx, k, c) : SweepToken(ctx, c, times[j - 1]),
          j + 1 == times.size() ? SampleDataToken(ctx, k + 1, c) : SweepToken(ctx, c, times[j + 1]), false};
}

// A sample_annotation's token: one per (agent, keyframe).
std::string AnnotationToken(const SceneContext& ctx, const AnnotationRow& r) {
  return ctx.tokens.Make("sample_annotation", ctx.si, r.agent, r.sample);
}

// The log record (one log per scene, as most nuScenes scenes come from separate logs); returns
// its token and sets *logfile, which names the sensor files.
std::string AddLog(const SceneContext& ctx, std::string* logfile) {
  const Location& loc = *ctx.spec.location;
  std::string date;
  *logfile = LogfileName(loc, ctx.spec.start_timestamp_us, &date);
  const std::string token = ctx.tokens.Make("log", ctx.si);
  ctx.tables.Add("log", {{"token", token},
                         {"logfile", *logfile},
                         {"vehicle", loc.vehicle},
                         {"date_captured", date},
                         {"location", loc.name}});
  return token;
}

// Fills the channels of `sensors`, adds their calibrated_sensor records and creates their
// samples/ folders (and sweeps/ ones, with sweeps).
void AddCalibratedSensors(const SceneContext& ctx, SensorSet* sensors) {
  const std::vector<CameraModel>& rig = ctx.rig;
  std::vector<std::string>& channels = sensors->channels;
  std::vector<Eigen::Isometry3d>& sensor_to_ego = sensors->sensor_to_ego;
  for (const CameraModel& cam : rig) channels.push_back(cam.channel), sensor_to_ego.push_back(cam.sensor_to_ego);
  channels.push_back("LIDAR_TOP");
  sensor_to_ego.push_back(LidarToEgo());
  for (size_t c = 0; c < channels.size(); ++c) {
    sensors->calib_tokens.push_back(ctx.tokens.Make("calibrated_sensor", ctx.si, c));
    Json intrinsic = Json::array();
    if (c < rig.size()) {
      for (int r = 0; r < 3; ++r) intrinsic.push_back(Json::array({rig[c].K(r, 0), rig[c].K(r, 1), rig[c].K(r, 2)}));
    }
    ctx.tables.Add("calibrated_sensor", {{"token", sensors->calib_tokens[c]},
                                         {"sensor_token", ctx.tables.SensorToken(channels[c])},
                                         {"translation", Arr3(sensor_to_ego[c].translation())},
                                         {"rotation", Quat(ToWxyz(Eigen::Quaterniond(sensor_to_ego[c].linear())))},
                                         {"camera_intrinsic", intrinsic}});
  }
  for (const std::string& ch : channels) {
    std::filesystem::create_directories(ctx.dataroot + "/samples/" + ch);
    if (ctx.spec.sweeps) std::filesystem::create_directories(ctx.dataroot + "/sweeps/" + ch);
  }
}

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

// Keyframe k's sample record, linked to its neighbours.
void AddSample(const SceneContext& ctx, int k, int64_t ts) {
  ctx.tables.Add("sample", {{"token", SampleToken(ctx, k)},
                            {"timestamp", ts},
                            {"scene_token", ctx.tokens.Make("scene", ctx.si)},
                            {"next", SampleToken(ctx, k + 1)},
                            {"prev", SampleToken(ctx, k - 1)}});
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

// Channel c's sample_data record at `at`, placed by `links`, and the ego_pose row of its own
// (token `pose_token`) that it points to, at the same instant.
void AddSampleData(const SceneContext& ctx, const SensorSet& sensors, const Instant& at, size_t c,
                   const std::string& pose_token, const ChainLinks& links, const std::string& rel) {
  const bool camera = c < ctx.rig.size();
  ctx.tables.Add("ego_pose", {{"token", pose_token},
                              {"translation", Json::array({at.ego.xy.x(), at.ego.xy.y(), 0.0})},
                              {"rotation", Quat(YawToWxyz(at.ego.yaw))},
                              {"timestamp", at.ts}});
  ctx.tables.Add("sample_data", {{"token", links.token},
                                 {"sample_token", links.sample},
                                 {"ego_pose_token", pose_token},
                                 {"calibrated_sensor_token", sensors.calib_tokens[c]},
                                 {"filename", rel},
                                 {"fileformat", camera ? "jpg" : "pcd"},
                                 {"width", camera ? ctx.rig[c].width : 0},
                                 {"height", camera ? ctx.rig[c].height : 0},
                                 {"timestamp", at.ts},
                                 {"is_key_frame", links.key_frame},
                                 {"next", links.next},
                                 {"prev", links.prev}});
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

// The n-th sample_annotation of an instance whose rows are rows[idx[...]], linked to its
// neighbours in the chain.
void AddSampleAnnotation(const SceneContext& ctx, const std::vector<AnnotationRow>& rows,
                         const std::vector<size_t>& idx, size_t n, const std::string& inst) {
  const AnnotationRow& r = rows[idx[n]];
  Json attrs = Json::array();
  for (const std::string& a : r.attributes) attrs.push_back(ctx.tables.AttributeToken(a));
  ctx.tables.Add("sample_annotation", {{"token", AnnotationToken(ctx, r)},
                                       {"sample_token", SampleToken(ctx, r.sample)},
                                       {"instance_token", inst},
                                       {"visibility_token", r.visibility},
                                       {"attribute_tokens", attrs},
                                       {"translation", Arr3(r.box.center)},
                                       {"size", Arr3(r.box.wlh)},
                                       {"rotation", Quat(YawToWxyz(r.box.yaw))},
                                       {"prev", n > 0 ? AnnotationToken(ctx, rows[idx[n - 1]]) : ""},
                                       {"next", n + 1 < idx.size() ? AnnotationToken(ctx, rows[idx[n + 1]]) : ""},
                                       {"num_lidar_pts", r.lidar_pts},
                                       {"num_radar_pts", r.radar_pts}});
}

// Instances and their annotation chains, in agent index order; returns the number of instances.
int AddInstances(const SceneContext& ctx, const std::vector<Agent>& agents, const std::vector<AnnotationRow>& rows) {
  std::map<int, std::vector<size_t>> by_agent;
  for (size_t r = 0; r < rows.size(); ++r) by_agent[rows[r].agent].push_back(r);
  for (const auto& [agent, idx] : by_agent) {
    const std::string inst = ctx.tokens.Make("instance", ctx.si, agent);
    ctx.tables.Add("instance", {{"token", inst},
                                {"category_token", ctx.tables.CategoryToken(agents[agent].category)},
                                {"nbr_annotations", static_cast<int>(idx.size())},
                                {"first_annotation_token", AnnotationToken(ctx, rows[idx.front()])},
                                {"last_annotation_token", AnnotationToken(ctx, rows[idx.back()])}});
    for (size_t n = 0; n < idx.size(); ++n) AddSampleAnnotation(ctx, rows, idx, n, inst);
  }
  return static_cast<int>(by_agent.size());
}

// The scene record, whose description summarises the world; returns its token.
std::string AddSceneRecord(const SceneContext& ctx, const std::vector<Agent>& agents, const std::string& log_token) {
  const Location& loc = *ctx.spec.location;
  int n_vehicles = 0, n_peds = 0;
  for (const Agent& a : agents) {
    n_vehicles += a.kind == AgentKind::kDriving || a.kind == AgentKind::kParked;
    n_peds += a.kind == AgentKind::kPedestrian;
  }
  const std::string token = ctx.tokens.Make("scene", ctx.si);
  ctx.tables.Add(
      "scene",
      {{"token", token},
       {"name", ctx.spec.name},
       {"description", (StrCat() << "Synthetic " << loc.name << " drive, " << (ctx.net.right_hand() ? "right" : "left")
                                 << "-hand traffic, " << n_vehicles << " vehicles, " << n_peds
                                 << " pedestrians, ego turns " << agents[0].route.turns << "x on its route")
                           .str()},
       {"log_token", log_token},
       {"nbr_samples", ctx.spec.num_samples},
       {"first_sample_token", SampleToken(ctx, 0)},
       {"last_sample_token", SampleToken(ctx, ctx.spec.num_samples - 1)}});
  return token;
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
