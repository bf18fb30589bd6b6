#include "stages/synthetic/scene_writer.h"

#include <cmath>
#include <ctime>
#include <filesystem>
#include <map>

#include <opencv2/imgcodecs.hpp>

#include "stages/synthetic/lidar.h"
#include "stages/synthetic/traffic_sim.h"
#include "stages/synthetic/visibility.h"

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
  std::snprintf(buf, sizeof(buf), "%s-%04d-%02d-%02d-%02d-%02d-%02d%c%02d00", loc.vehicle.c_str(),
                tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                loc.utc_offset_hours < 0 ? '-' : '+', std::abs(loc.utc_offset_hours));
  std::snprintf(day, sizeof(day), "%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
  *date = day;
  return buf;
}

std::vector<std::string> AttributesFor(const Agent& a, double speed) {
  const bool cycle = a.category == "vehicle.bicycle" || a.category == "vehicle.motorcycle";
  switch (a.kind) {
    case AgentKind::kParked:
      return {cycle ? "cycle.without_rider" : "vehicle.parked"};
    case AgentKind::kDriving:
      if (cycle) return {"cycle.with_rider"};
      return {speed < 0.3 ? "vehicle.stopped" : "vehicle.moving"};
    case AgentKind::kPedestrian:
      return {speed < 0.3 ? "pedestrian.standing" : "pedestrian.moving"};
    default:
      return {};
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

}  // namespace

StatusOr<SceneResult> WriteScene(const SceneSpec& spec, const std::vector<CameraModel>& rig,
                                 const std::string& dataroot, const TokenFactory& tokens,
                                 NuScenesTables& tables) {
  const Location& loc = *spec.location;
  const RoadNetwork& net = *loc.net;
  const uint64_t si = static_cast<uint64_t>(spec.index);
  Rng rng = Rng(spec.seed).Derive("scene", si);
  SceneResult result;

  // Log and calibration (one log per scene, as most nuScenes scenes come from separate logs).
  std::string date;
  const std::string logfile = LogfileName(loc, spec.start_timestamp_us, &date);
  result.log_token = tokens.Make("log", si);
  tables.Add("log", {{"token", result.log_token},
                     {"logfile", logfile},
                     {"vehicle", loc.vehicle},
                     {"date_captured", date},
                     {"location", loc.name}});
  std::vector<std::string> channels;
  std::vector<Eigen::Isometry3d> sensor_to_ego;
  for (const CameraModel& cam : rig) channels.push_back(cam.channel), sensor_to_ego.push_back(cam.sensor_to_ego);
  channels.push_back("LIDAR_TOP");
  sensor_to_ego.push_back(LidarToEgo());
  std::vector<std::string> calib_tokens;
  for (size_t c = 0; c < channels.size(); ++c) {
    calib_tokens.push_back(tokens.Make("calibrated_sensor", si, c));
    Json intrinsic = Json::array();
    if (c < rig.size()) {
      for (int r = 0; r < 3; ++r) intrinsic.push_back(Json::array({rig[c].K(r, 0), rig[c].K(r, 1), rig[c].K(r, 2)}));
    }
    tables.Add("calibrated_sensor",
               {{"token", calib_tokens[c]},
                {"sensor_token", tables.SensorToken(channels[c])},
                {"translation", Arr3(sensor_to_ego[c].translation())},
                {"rotation", Quat(ToWxyz(Eigen::Quaterniond(sensor_to_ego[c].linear())))},
                {"camera_intrinsic", intrinsic}});
  }
  for (const std::string& ch : channels) {
    std::filesystem::create_directories(dataroot + "/samples/" + ch);
  }

  // The world in motion.
  SpawnParams sp;
  sp.duration_s = spec.num_samples * kKeyframeIntervalUs / 1e6 + 1.0;
  Rng spawn_rng = rng.Derive("spawn");
  const std::vector<Agent> agents = SpawnAgents(net, sp, spawn_rng);
  Rng sim_rng = rng.Derive("sim");
  const KeyframeStates states = Simulate(net, agents, spec.num_samples, kKeyframeIntervalUs / 1e6, sim_rng);

  std::vector<CameraRenderer> renderers;
  for (const CameraModel& cam : rig) renderers.emplace_back(cam, &net);

  auto sample_token = [&](int k) { return k < 0 || k >= spec.num_samples ? std::string() : tokens.Make("sample", si, k); };
  auto sd_token = [&](int k, size_t c) {
    return k < 0 || k >= spec.num_samples ? std::string() : tokens.Make("sample_data", si, k, c);
  };

  std::vector<AnnotationRow> rows;
  result.manifest = Json::array();
  for (int k = 0; k < spec.num_samples; ++k) {
    const int64_t ts = spec.start_timestamp_us + k * kKeyframeIntervalUs;
    const AgentState& ego = states[k][0];
    const Eigen::Isometry3d ego_to_global = PlanarPose(ego.xy, ego.yaw);
    tables.Add("sample", {{"token", sample_token(k)},
                          {"timestamp", ts},
                          {"scene_token", tokens.Make("scene", si)},
                          {"next", sample_token(k + 1)},
                          {"prev", sample_token(k - 1)}});

    std::vector<SceneBox> boxes;
    for (size_t a = 1; a < agents.size(); ++a) {
      const AgentState& st = states[k][a];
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

    // Sensors: each sample_data gets its own ego_pose row (same instant: keyframe sync).
    VisibilityAccumulator visibility;
    LidarScan scan;
    for (size_t c = 0; c < channels.size(); ++c) {
      const std::string& ch = channels[c];
      const bool camera = c < rig.size();
      const std::string rel = "samples/" + ch + "/" + logfile + "__" + ch + "__" +
                              std::to_string(ts) + (camera ? ".jpg" : ".pcd.bin");
      if (camera) {
        const RenderOutput out = renderers[c].Render(ego_to_global, boxes);
        visibility.AddCamera(out);
        TBP_RETURN_IF_ERROR(WriteJpeg(dataroot + "/" + rel, out.image, spec.jpeg_quality));
      } else {
        scan = ScanLidar(ego_to_global * sensor_to_ego[c], boxes, &net);
        TBP_RETURN_IF_ERROR(WritePcdBin(dataroot + "/" + rel, scan));
      }
      const std::string pose_token = tokens.Make("ego_pose", si, k, c);
      tables.Add("ego_pose", {{"token", pose_token},
                              {"translation", Json::array({ego.xy.x(), ego.xy.y(), 0.0})},
                              {"rotation", Quat(YawToWxyz(ego.yaw))},
                              {"timestamp", ts}});
      tables.Add("sample_data", {{"token", sd_token(k, c)},
                                 {"sample_token", sample_token(k)},
                                 {"ego_pose_token", pose_token},
                                 {"calibrated_sensor_token", calib_tokens[c]},
                                 {"filename", rel},
                                 {"fileformat", camera ? "jpg" : "pcd"},
                                 {"width", camera ? rig[c].width : 0},
                                 {"height", camera ? rig[c].height : 0},
                                 {"timestamp", ts},
                                 {"is_key_frame", true},
                                 {"next", sd_token(k + 1, c)},
                                 {"prev", sd_token(k - 1, c)}});
    }

    // Annotations: everything near the ego, seen or not (visibility says how well).
    const Eigen::Isometry3d global_to_ego = ego_to_global.inverse();
    int n_ann = 0, n_vehicle_visible = 0;
    for (const SceneBox& b : boxes) {
      const Vec3 local = global_to_ego * b.box.center;
      if (std::abs(local.x()) > kAnnotationRange || std::abs(local.y()) > kAnnotationRange) continue;
      const Agent& agent = agents[b.id];
      const auto hit = scan.hits.find(b.id);
      const int lidar_pts = hit == scan.hits.end() ? 0 : hit->second;
      AnnotationRow row{b.id, k, b.box, AttributesFor(agent, states[k][b.id].speed),
                        visibility.Token(b.id), lidar_pts,
                        RadarPoints(agent, lidar_pts, local.head<2>().norm())};
      if (agent.category.rfind("vehicle", 0) == 0 && row.visibility != "1") ++n_vehicle_visible;
      rows.push_back(std::move(row));
      ++n_ann;
    }
    result.manifest.push_back({{"sample_token", sample_token(k)},
                               {"timestamp", ts},
                               {"num_annotations", n_ann},
                               {"num_visible_vehicles", n_vehicle_visible},
                               {"lidar_points", static_cast<int64_t>(scan.size())}});
  }

  // Instances and their annotation chains, in order of first appearance.
  std::map<int, std::vector<size_t>> by_agent;
  for (size_t r = 0; r < rows.size(); ++r) by_agent[rows[r].agent].push_back(r);
  auto ann_token = [&](const AnnotationRow& r) { return tokens.Make("sample_annotation", si, r.agent, r.sample); };
  for (const auto& [agent, idx] : by_agent) {
    const std::string inst = tokens.Make("instance", si, agent);
    tables.Add("instance", {{"token", inst},
                            {"category_token", tables.CategoryToken(agents[agent].category)},
                            {"nbr_annotations", static_cast<int>(idx.size())},
                            {"first_annotation_token", ann_token(rows[idx.front()])},
                            {"last_annotation_token", ann_token(rows[idx.back()])}});
    for (size_t n = 0; n < idx.size(); ++n) {
      const AnnotationRow& r = rows[idx[n]];
      Json attrs = Json::array();
      for (const std::string& a : r.attributes) attrs.push_back(tables.AttributeToken(a));
      tables.Add("sample_annotation",
                 {{"token", ann_token(r)},
                  {"sample_token", sample_token(r.sample)},
                  {"instance_token", inst},
                  {"visibility_token", r.visibility},
                  {"attribute_tokens", attrs},
                  {"translation", Arr3(r.box.center)},
                  {"size", Arr3(r.box.wlh)},
                  {"rotation", Quat(YawToWxyz(r.box.yaw))},
                  {"prev", n > 0 ? ann_token(rows[idx[n - 1]]) : ""},
                  {"next", n + 1 < idx.size() ? ann_token(rows[idx[n + 1]]) : ""},
                  {"num_lidar_pts", r.lidar_pts},
                  {"num_radar_pts", r.radar_pts}});
    }
  }
  result.annotations = static_cast<int>(rows.size());
  result.instances = static_cast<int>(by_agent.size());
  result.samples = spec.num_samples;

  int n_vehicles = 0, n_peds = 0;
  for (const Agent& a : agents) {
    n_vehicles += a.kind == AgentKind::kDriving || a.kind == AgentKind::kParked;
    n_peds += a.kind == AgentKind::kPedestrian;
  }
  result.scene_token = tokens.Make("scene", si);
  tables.Add("scene", {{"token", result.scene_token},
                       {"name", spec.name},
                       {"description", (StrCat() << "Synthetic " << loc.name << " drive, "
                                                << (net.right_hand() ? "right" : "left")
                                                << "-hand traffic, " << n_vehicles << " vehicles, "
                                                << n_peds << " pedestrians, ego turns "
                                                << agents[0].route.turns << "x on its route").str()},
                       {"log_token", result.log_token},
                       {"nbr_samples", spec.num_samples},
                       {"first_sample_token", sample_token(0)},
                       {"last_sample_token", sample_token(spec.num_samples - 1)}});
  return result;
}

}  // namespace tbp::synthetic
