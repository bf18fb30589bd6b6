#include "tests/nuscenes/fixture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace tbp::nuscenes::testing {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// 32 hex characters: an 8-digit kind tag and a 24-digit counter, unique across tables.
std::string Tok(unsigned kind, unsigned n) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%08x%024x", kind, n);
  return buf;
}

json Wxyz(const Eigen::Quaterniond& q) { return json::array({q.w(), q.x(), q.y(), q.z()}); }

Eigen::Quaterniond Yaw(double yaw) { return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())); }

// Camera (x right, y down, z forward) to ego (x forward, y left, z up), looking along `yaw`.
Eigen::Quaterniond CameraRotation(double yaw) {
  Eigen::Matrix3d axes;
  axes.col(0) = Eigen::Vector3d(0, -1, 0);  // image right = ego right
  axes.col(1) = Eigen::Vector3d(0, 0, -1);  // image down = ego down
  axes.col(2) = Eigen::Vector3d(1, 0, 0);   // optical axis = ego forward
  return Yaw(yaw) * Eigen::Quaterniond(axes);
}

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

}  // namespace

int Fixture::Find(const std::string& table, const std::string& token) const {
  const json& rows = tables.at(table);
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].value("token", "") == token) return static_cast<int>(i);
  }
  ADD_FAILURE() << "fixture has no " << table << " " << token;
  return -1;
}

json& Fixture::Record(const std::string& table, const std::string& token) {
  const int i = Find(table, token);
  if (i < 0) throw std::runtime_error("fixture record not found: " + table + " " + token);
  return tables.at(table)[i];
}

std::string Fixture::AddSweep(int scene, int key, int channel) {
  const std::string key_frame = key_frames.at(scene_samples.at(scene).at(key)).at(channel);
  json& before = Record("sample_data", key_frame);
  const std::string next = before["next"];
  const json& after = Record("sample_data", next);
  const int64_t ts = (before["timestamp"].get<int64_t>() + after["timestamp"].get<int64_t>()) / 2;
  const json& scene_row = Record("scene", scenes.at(scene));
  const std::string logfile = Record("log", scene_row["log_token"])["logfile"];
  const std::string& ch = kChannels.at(channel);
  const bool lidar = ch == "LIDAR_TOP";
  const std::string token = Tok(0x5e0, static_cast<unsigned>(tables.at("sample_data").size()));
  const std::string pose = Tok(0xe90, static_cast<unsigned>(tables.at("ego_pose").size()));
  json pose_row = Record("ego_pose", before["ego_pose_token"]);
  pose_row["token"] = pose;
  pose_row["timestamp"] = ts;
  tables.at("ego_pose").push_back(pose_row);
  json sweep = before;
  sweep["token"] = token;
  sweep["sample_token"] = scene_samples.at(scene).at(key + 1);
  sweep["ego_pose_token"] = pose;
  sweep["timestamp"] = ts;
  sweep["is_key_frame"] = false;
  sweep["filename"] =
      "sweeps/" + ch + "/" + logfile + "__" + ch + "__" + std::to_string(ts) + (lidar ? ".pcd.bin" : ".jpg");
  sweep["prev"] = key_frame;
  sweep["next"] = next;
  before["next"] = token;
  Record("sample_data", next)["prev"] = token;
  tables.at("sample_data").push_back(sweep);
  return token;
}

void Fixture::Write(const std::string& root) const {
  for (const auto& [name, rows] : tables) {
    WriteText(fs::path(root) / kVersion / (name + ".json"), rows.dump(1));
  }
  for (const auto& m : tables.at("map")) {
    if (m.contains("filename") && m["filename"].is_string()) {
      const std::string f = m["filename"];
      if (!f.empty() && f[0] != '/' && f.find("..") == std::string::npos) {
        WriteText(fs::path(root) / f, "\x89PNG\r\n\x1a\n");
      }
    }
  }
  for (const auto& sd : tables.at("sample_data")) {
    if (!sd.contains("filename") || !sd["filename"].is_string()) continue;
    const std::string f = sd["filename"];
    if (!f.empty() && f[0] != '/' && f.find("..") == std::string::npos) {
      WriteText(fs::path(root) / f, "bytes");
    }
  }
}

Fixture MakeFixture(int samples_per_scene) {
  Fixture f;
  for (const char* t : {"attribute", "calibrated_sensor", "category", "ego_pose", "instance", "log", "map", "sample",
                        "sample_annotation", "sample_data", "scene", "sensor", "visibility"}) {
    f.tables[t] = json::array();
  }
  auto& T = f.tables;
  unsigned counter = 0;
  auto tok = [&counter](unsigned kind) { return Tok(kind, ++counter); };

  const char* levels[] = {"v0-40", "v40-60", "v60-80", "v80-100"};
  for (int v = 0; v < 4; ++v) {
    T["visibility"].push_back({{"token", std::to_string(v + 1)}, {"level", levels[v]}, {"description", "visible"}});
  }
  std::vector<std::string> attributes;
  for (const char* name : {"vehicle.moving", "pedestrian.standing"}) {
    attributes.push_back(tok(0xa));
    T["attribute"].push_back({{"token", attributes.back()}, {"name", name}, {"description", ""}});
  }
  std::vector<std::string> categories;
  for (const char* name : {"vehicle.car", "human.pedestrian.adult", "vehicle.truck"}) {
    categories.push_back(tok(0xc));
    T["category"].push_back({{"token", categories.back()}, {"name", name}, {"description", ""}});
  }
  std::vector<std::string> sensors;
  for (const auto& ch : kChannels) {
    sensors.push_back(tok(0x5e));
    T["sensor"].push_back(
        {{"token", sensors.back()}, {"channel", ch}, {"modality", ch == "LIDAR_TOP" ? "lidar" : "camera"}});
  }
  const double camera_yaws[] = {0.0, -55.0, -110.0, 180.0, 110.0, 55.0};
  const char* locations[] = {"boston-seaport", "singapore-onenorth"};
  const char* logfiles[] = {"n015-2018-07-24-11-22-45+0800", "n008-2018-08-01-15-16-36-0400"};
  const char* map_files[] = {"maps/36092f0b03a857c6a3403e25b4b7aab3.png", "maps/53992ee3023e5494b90c316c183be829.png"};
  std::vector<std::vector<std::string>> calibrations(2);
  for (int l = 0; l < 2; ++l) {
    f.logs.push_back(tok(0x10));
    T["log"].push_back({{"token", f.logs[l]},
                        {"logfile", logfiles[l]},
                        {"vehicle", "n015"},
                        {"date_captured", "2018-07-24"},
                        {"location", locations[l]}});
    f.maps.push_back(tok(0x3a));
    T["map"].push_back({{"token", f.maps[l]},
                        {"log_tokens", json::array({f.logs[l]})},
                        {"category", "semantic_prior"},
                        {"filename", map_files[l]}});
    for (size_t c = 0; c < kChannels.size(); ++c) {
      calibrations[l].push_back(tok(0xca));
      json cs = {{"token", calibrations[l].back()}, {"sensor_token", sensors[c]}};
      if (kChannels[c] == "LIDAR_TOP") {
        cs["translation"] = {0.94, 0.0, 1.84};
        cs["rotation"] = Wxyz(Yaw(-M_PI / 2));
        cs["camera_intrinsic"] = json::array();
      } else {
        const double yaw = camera_yaws[c] * M_PI / 180.0;
        cs["translation"] = {1.5 * std::cos(yaw), 0.5 * std::sin(yaw), 1.5};
        cs["rotation"] = Wxyz(CameraRotation(yaw));
        cs["camera_intrinsic"] = {{1266.4 + c, 0.0, 816.3}, {0.0, 1266.4 + c, 491.5}, {0.0, 0.0, 1.0}};
      }
      T["calibrated_sensor"].push_back(cs);
    }
  }

  const char* scene_names[] = {"scene-0061", "scene-0103"};
  for (int s = 0; s < 2; ++s) {
    f.scenes.push_back(tok(0x5c));
    std::vector<std::string> samples;
    for (int k = 0; k < samples_per_scene; ++k) samples.push_back(tok(0x5a));
    f.scene_samples.push_back(samples);
    T["scene"].push_back({{"token", f.scenes[s]},
                          {"name", scene_names[s]},
                          {"description", "fixture"},
                          {"log_token", f.logs[s]},
                          {"nbr_samples", samples_per_scene},
                          {"first_sample_token", samples.front()},
                          {"last_sample_token", samples.back()}});
    const int64_t t0 = 1532402927000000 + s * 100000000LL;
    std::vector<json> sample_rows;
    std::vector<std::string> previous(kChannels.size());
    std::vector<int> previous_row(kChannels.size(), -1);
    for (int k = 0; k < samples_per_scene; ++k) {
      const int64_t ts = t0 + k * 500000;
      sample_rows.push_back({{"token", samples[k]},
                             {"timestamp", ts},
                             {"scene_token", f.scenes[s]},
                             {"prev", k > 0 ? samples[k - 1] : ""},
                             {"next", k + 1 < samples_per_scene ? samples[k + 1] : ""}});
      for (size_t c = 0; c < kChannels.size(); ++c) {
        const int64_t sd_ts = ts + 1000 * static_cast<int64_t>(c);
        const std::string pose = tok(0xe9);
        T["ego_pose"].push_back({{"token", pose},
                                 {"timestamp", sd_ts},
                                 {"translation", {100.0 * s + 5.0 * k, 2.0 * k, 0.0}},
                                 {"rotation", Wxyz(Yaw(0.1 * k + 0.01 * c))}});
        const std::string sd = tok(0x5d);
        f.key_frames[samples[k]].push_back(sd);
        const bool lidar = kChannels[c] == "LIDAR_TOP";
        const std::string filename = "samples/" + kChannels[c] + "/" + logfiles[s] + "__" + kChannels[c] + "__" +
                                     std::to_string(sd_ts) + (lidar ? ".pcd.bin" : ".jpg");
        T["sample_data"].push_back({{"token", sd},
                                    {"sample_token", samples[k]},
                                    {"ego_pose_token", pose},
                                    {"calibrated_sensor_token", calibrations[s][c]},
                                    {"timestamp", sd_ts},
                                    {"fileformat", lidar ? "pcd" : "jpg"},
                                    {"is_key_frame", true},
                                    {"height", lidar ? 0 : 900},
                                    {"width", lidar ? 0 : 1600},
                                    {"filename", filename},
                                    {"prev", previous[c]},
                                    {"next", ""}});
        if (previous_row[c] >= 0) T["sample_data"][previous_row[c]]["next"] = sd;
        previous[c] = sd;
        previous_row[c] = static_cast<int>(T["sample_data"].size()) - 1;
      }
    }
    // Scene 1's samples go to the file in reverse: order must come from the next chain.
    if (s == 1) std::reverse(sample_rows.begin(), sample_rows.end());
    for (auto& r : sample_rows) T["sample"].push_back(r);
  }

  // Instances: a car through all of scene 0, a pedestrian in its key frames 1-2, a truck
  // in the first 3 key frames of scene 1.
  struct Track {
    int scene, first, count, category;
  };
  const Track tracks[] = {{0, 0, samples_per_scene, 0}, {0, 1, 2, 1}, {1, 0, 3, 2}};
  for (const Track& tr : tracks) {
    const std::string inst = tok(0x1a);
    f.instances.push_back(inst);
    std::vector<std::string> anns;
    for (int k = 0; k < tr.count; ++k) anns.push_back(tok(0xa2));
    T["instance"].push_back({{"token", inst},
                             {"category_token", categories[tr.category]},
                             {"nbr_annotations", tr.count},
                             {"first_annotation_token", anns.front()},
                             {"last_annotation_token", anns.back()}});
    for (int k = 0; k < tr.count; ++k) {
      const int key = tr.first + k;
      T["sample_annotation"].push_back({{"token", anns[k]},
                                        {"sample_token", f.scene_samples[tr.scene][key]},
                                        {"instance_token", inst},
                                        {"visibility_token", std::to_string(1 + (key % 4))},
                                        {"attribute_tokens", json::array({attributes[tr.category == 1 ? 1 : 0]})},
                                        {"translation", {100.0 * tr.scene + 5.0 * key + 10.0, 3.0, 0.8}},
                                        {"size", tr.category == 1 ? json{0.6, 0.7, 1.8} : json{1.9, 4.5, 1.6}},
                                        {"rotation", Wxyz(Yaw(0.2))},
                                        {"num_lidar_pts", 10},
                                        {"num_radar_pts", 1},
                                        {"prev", k > 0 ? anns[k - 1] : ""},
                                        {"next", k + 1 < tr.count ? anns[k + 1] : ""}});
    }
  }
  return f;
}

std::string FreshDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir =
      fs::path(::testing::TempDir()) / "tbp_nuscenes" / (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace tbp::nuscenes::testing
