// The table rows of one scene and the tokens that link them (scene_records.h).
#include "data/synthetic/scene_records.h"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>

#include "data/synthetic/sweeps.h"

namespace tbp::synthetic {
namespace {

using Json = nlohmann::ordered_json;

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

// Channel c's sample_data token at keyframe k; empty outside the scene, as for SampleToken.
std::string SampleDataToken(const SceneContext& ctx, int k, size_t c) {
  return k < 0 || k >= ctx.spec.num_samples ? std::string() : ctx.tokens.Make("sample_data", ctx.si, k, c);
}

// A sweep's sample_data token, from its channel and timestamp (unique along the channel), in a
// token kind of its own: the keyframes' tokens do not move.
std::string SweepToken(const SceneContext& ctx, size_t c, int64_t ts) {
  return ctx.tokens.Make("sweep_sample_data", ctx.si, c, static_cast<uint64_t>(ts));
}

// A sample_annotation's token: one per (agent, keyframe).
std::string AnnotationToken(const SceneContext& ctx, const AnnotationRow& r) {
  return ctx.tokens.Make("sample_annotation", ctx.si, r.agent, r.sample);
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

}  // namespace

std::string SampleToken(const SceneContext& ctx, int k) {
  return k < 0 || k >= ctx.spec.num_samples ? std::string() : ctx.tokens.Make("sample", ctx.si, k);
}

std::vector<int64_t> SweepTimes(const SceneContext& ctx, int k, size_t c) {
  if (!ctx.spec.sweeps || k < 0 || k + 1 >= ctx.spec.num_samples) return {};
  const bool camera = c < ctx.rig.size();
  Rng rng = Rng(ctx.spec.seed).Derive("sweeps", ctx.si).Derive(camera ? ctx.rig[c].channel : "LIDAR_TOP", k);
  return SweepTimestamps(ctx.spec.start_timestamp_us + k * kKeyframeIntervalUs, kKeyframeIntervalUs,
                         camera ? kCameraSweeps : kLidarSweeps, camera ? kCameraJitterUs : 0, rng);
}

std::string SweepPoseToken(const SceneContext& ctx, size_t c, int64_t ts) {
  return ctx.tokens.Make("sweep_ego_pose", ctx.si, c, static_cast<uint64_t>(ts));
}

ChainLinks KeyframeLinks(const SceneContext& ctx, int k, size_t c) {
  const std::vector<int64_t> before = SweepTimes(ctx, k - 1, c), after = SweepTimes(ctx, k, c);
  return {SampleDataToken(ctx, k, c), SampleToken(ctx, k),
          before.empty() ? SampleDataToken(ctx, k - 1, c) : SweepToken(ctx, c, before.back()),
          after.empty() ? SampleDataToken(ctx, k + 1, c) : SweepToken(ctx, c, after.front()), true};
}

ChainLinks SweepLinks(const SceneContext& ctx, int k, size_t c, const std::vector<int64_t>& times, size_t j) {
  return {SweepToken(ctx, c, times[j]), SampleToken(ctx, k + 1),
          j == 0 ? SampleDataToken(ctx, k, c) : SweepToken(ctx, c, times[j - 1]),
          j + 1 == times.size() ? SampleDataToken(ctx, k + 1, c) : SweepToken(ctx, c, times[j + 1]), false};
}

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

void AddSample(const SceneContext& ctx, int k, int64_t ts) {
  ctx.tables.Add("sample", {{"token", SampleToken(ctx, k)},
                            {"timestamp", ts},
                            {"scene_token", ctx.tokens.Make("scene", ctx.si)},
                            {"next", SampleToken(ctx, k + 1)},
                            {"prev", SampleToken(ctx, k - 1)}});
}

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

}  // namespace tbp::synthetic
